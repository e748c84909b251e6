"""Correctness of the fast paths of the kernels: the twisted tridiagonal solver, the
vectorised limited face weights and the Jacobian built from them, the positivity
test fused into the step, and the flush-to-zero mode of the time loop.  (Their speed
is measured in benchmarks/kernel_profile.py, not here.)"""

import numpy as np
import pytest

import hlcreep
from hlcreep.grid import Grid
from hlcreep.kernels import fpenv
from hlcreep.kernels import linalg as la
from hlcreep.kernels import operators as ops
from hlcreep.kernels import rosenbrock as ros

LIMITERS = [ops.LIMITER_VANLEER, ops.LIMITER_KOREN, ops.LIMITER_MINMOD]


def _tridiag(n, rng, dominant=True):
    lo = rng.normal(size=n)
    up = rng.normal(size=n)
    di = (4.0 if dominant else 0.5) + rng.random(n)
    lo[0] = 0.0
    up[-1] = 0.0
    M = np.diag(di) + np.diag(lo[1:], -1) + np.diag(up[:-1], 1)
    return lo, di, up, M


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 8, 9, 100, 101])
def test_twisted_solves_match_a_dense_solve(n):
    rng = np.random.default_rng(n)
    lo, di, up, M = _tridiag(n, rng)
    fw, bw, inv = np.empty(n), np.empty(n), np.empty(n)
    la.factor_tridiag(lo, di, up, fw, bw, inv)
    r = [rng.normal(size=n) for _ in range(3)]
    ref = [np.linalg.solve(M, v) for v in r]
    x = np.empty(n)
    la.solve_tridiag(fw, bw, inv, r[0], x)
    np.testing.assert_allclose(x, ref[0], rtol=0, atol=1e-13)
    y = r[1].copy()
    la.solve_tridiag(fw, bw, inv, y, y)  # in place
    np.testing.assert_allclose(y, ref[1], rtol=0, atol=1e-13)
    X = [np.empty(n) for _ in range(3)]
    la.solve_tridiag3(fw, bw, inv, r[0], X[0], r[1], X[1], r[2], X[2])
    for k in range(3):
        np.testing.assert_allclose(X[k], ref[k], rtol=0, atol=1e-13)


def _model_state(kind):
    """A mid-run density of a default creep (central faces) or start-up (limited faces)
    run, its mesh geometry, rate and Gamma."""
    if kind == "creep":
        alpha = 0.3
        ds = hlcreep.creep(alpha, 0.28, dsigma=0.2, t_end=10.0, snapshots=[5.0],
                           estimate_error=False)
    else:
        alpha = 0.2
        ds = hlcreep.startup(alpha, 0.26, 1e-2, t_end=200.0, snapshots=[150.0],
                             estimate_error=False)
    g = Grid.from_faces(ds.s_face.values)
    P = np.array(ds.P.values[0])
    geo = ops.make_geometry(g.x, g.h, g.theta, 1, alpha)
    return geo, P, alpha


@pytest.mark.parametrize("kind", ["creep", "startup"])
@pytest.mark.parametrize("hd", [1e-3, 1.0, 1e6])
def test_twisted_solve_of_the_model_matrix(kind, hd):
    # W's tridiagonal part at the model's own states, up to the steps of steady flow
    geo, P, alpha = _model_state(kind)
    n = P.size
    Gam = float(geo.b @ P)
    g = 1e-2 if kind == "startup" else float(geo.c @ P)
    lim = ops.LIMITER_VANLEER if kind == "startup" else ops.LIMITER_NONE
    am, out = np.empty(n), np.empty(n)
    ops.rhs(P, g, Gam, alpha, 0.0, geo, lim, out, am)
    lo, di, up = np.empty(n), np.empty(n), np.empty(n)
    ops.build_M(g, alpha * Gam, hd, geo, lim, am, lo, di, up)
    M = np.diag(di) + np.diag(lo[1:], -1) + np.diag(up[:-1], 1)
    fw, bw, inv = np.empty(n), np.empty(n), np.empty(n)
    la.factor_tridiag(lo, di, up, fw, bw, inv)
    x = np.empty(n)
    la.solve_tridiag(fw, bw, inv, P, x)
    # residual relative to the size of the terms (M is ill-conditioned at large hd)
    scale = np.abs(M) @ np.abs(x) + np.abs(P)
    assert np.max(np.abs(M @ x - P) / scale) < 1e-13


def _states(rng, n=40):
    """Smooth, rough, with plateaus (r = 0/0) and extrema: the limiter's cases."""
    s = np.linspace(-2, 2, n)
    yield np.exp(-s ** 2 / 0.1)
    yield rng.random(n)
    p = np.exp(-s ** 2)
    p[10:15] = p[10]
    p[25] = p[24]
    yield p
    yield np.where(np.abs(s) < 0.5, 1.0, 0.0)


@pytest.mark.parametrize("limiter", LIMITERS)
def test_vectorised_face_weights_equal_the_per_face_definition(limiter):
    rng = np.random.default_rng(7)
    n = 40
    faces = np.concatenate([[-3.0], np.sort(rng.uniform(-2.9, 2.9, n - 1)), [3.0]])
    faces[np.argmin(np.abs(faces - 1.0))] = 1.0
    faces[np.argmin(np.abs(faces + 1.0))] = -1.0
    faces[np.argmin(np.abs(faces))] = 0.0
    g_ = Grid.from_faces(faces)
    geo = ops.make_geometry(g_.x, g_.h, g_.theta, 1, 0.3)
    am = np.empty(n)
    checked = 0
    for P in _states(rng, n):
        for g in (1e-2, -1e-2, 1.0, -3.0, 0.0):
            for D in (0.0, 1e-6, 1e-3, 1.0):
                ops.face_weights(P, g, D, geo, limiter, am)
                for j in range(n - 1):
                    ref_m, ref_p = ops.limited_weights(P, g, D, geo.dxc, geo.wm, geo.wp,
                                                       geo.theta, limiter, j)
                    assert abs(am[j] - ref_m) < 1e-14, (g, D, j)
                    assert abs((1.0 - am[j]) - ref_p) < 1e-14, (g, D, j)
                    checked += 1
    assert checked > 2000


@pytest.mark.parametrize("kind", ["creep", "startup"])
def test_rhs_and_jacobian_with_stored_weights_equal_the_per_face_operator(kind):
    """f(P) and M = I - hd T0 with the weights of the face pass equal the operator
    assembled face by face from limited_weights (the Picard Jacobian frozen at P)."""
    geo, P, alpha = _model_state(kind)
    n = P.size
    Gam = float(geo.b @ P)
    g = 1e-2 if kind == "startup" else -0.05
    D = alpha * Gam
    hd = 0.3
    am, out = np.empty(n), np.empty(n)
    ops.rhs(P, g, Gam, alpha, 0.0, geo, ops.LIMITER_VANLEER, out, am)
    lo, di, up = np.empty(n), np.empty(n), np.empty(n)
    ops.build_M(g, D, hd, geo, ops.LIMITER_VANLEER, am, lo, di, up)
    # reference: face by face
    T = np.zeros((n, n))
    f_ref = -geo.theta * P
    for j in range(n - 1):
        a_m, a_p = ops.limited_weights(P, g, D, geo.dxc, geo.wm, geo.wp, geo.theta,
                                       ops.LIMITER_VANLEER, j)
        a = g * a_m + D * geo.idx[j]
        c = g * a_p - D * geo.idx[j]
        F = a * P[j] + c * P[j + 1]
        f_ref[j] -= F * geo.ih[j]
        f_ref[j + 1] += F * geo.ih[j + 1]
        T[j, j] -= a * geo.ih[j]
        T[j, j + 1] -= c * geo.ih[j]
        T[j + 1, j] += a * geo.ih[j + 1]
        T[j + 1, j + 1] += c * geo.ih[j + 1]
    f_ref[geo.i0m] += Gam * geo.e0[geo.i0m]
    f_ref[geo.i0p] += Gam * geo.e0[geo.i0p]
    T -= np.diag(geo.theta)
    M_ref = np.eye(n) - hd * T
    M = np.diag(di) + np.diag(lo[1:], -1) + np.diag(up[:-1], 1)
    scale = np.abs(geo.ih).max() * (abs(g) + D * geo.idx.max()) * np.abs(P).max()
    assert np.max(np.abs(out - f_ref)) < 1e-13 * scale
    assert np.max(np.abs(M - M_ref)) < 1e-13 * (1.0 + np.abs(M_ref).max())


def test_fused_positivity_minimum_is_the_least_value_of_the_dense_output():
    """The step's y_min (rate control) is min over cells and 0 < th <= 1 of the dense
    output, and decides negativity exactly as the separate scan goes_negative."""
    geo, P, alpha = _model_state("startup")
    n = P.size
    Gam = float(geo.b @ P)
    g = 1e-2
    wk = ros.make_work(n)
    ops.rhs(P, g, Gam, alpha, 0.0, geo, ops.LIMITER_VANLEER, wk.F0, wk.amP)
    rtol, atol = 1e-5, 1e-9
    th = np.linspace(0.0, 1.0, 2001)[1:]
    w1, w2 = ros.dense_weights(th)
    for dt in (0.5, 20.0, 400.0):
        out = ros.step(P, 0.0, Gam, g, g, dt, alpha, 0.0, geo, ops.LIMITER_VANLEER, 0, 0, g, g,
                       0.0, rtol, atol, atol, 0.0, wk)
        pn_min, pn_max, y_min = out[8], out[9], out[10]
        Y = P[:, None] + dt * (w1[None, :] * wk.k1[:, None] + w2[None, :] * wk.k2[:, None])
        assert pn_min == wk.Pn.min() and pn_max == wk.Pn.max()
        assert y_min <= Y.min() + 1e-15 * np.abs(Y).max()
        assert y_min >= Y.min() - 1e-6 * np.abs(Y).max()  # the sampled grid misses the vertex
        for tol in (1e-12, 1e-6, 1e-3):
            fused = y_min < -tol * min(1.0, max(0.0, pn_max))
            assert fused == ros.goes_negative(P, wk.Pn, wk.k1, wk.k2, dt, tol)


@pytest.mark.skipif(not fpenv.ACTIVE, reason="flush-to-zero is an x86-64 mode")
def test_flush_to_zero_is_on_inside_the_kernel_and_restored_after():
    from numba import njit

    @njit
    def mode():  # the control bits; bits 0-5 are the sticky exception flags
        return fpenv.get_fpmode() & ~0x3F

    @njit
    def product_under_ftz(x, m):
        old = fpenv.get_fpmode()
        fpenv.set_fpmode(old | fpenv.FTZ_DAZ)
        y = x * m
        fpenv.set_fpmode(old)
        return y

    before = mode()
    assert before & fpenv.FTZ_DAZ == 0  # Python runs with IEEE subnormals
    tiny = 1e-300
    assert product_under_ftz(tiny, 1e-10) == 0.0  # flushed under FTZ
    assert tiny * 1e-10 > 0.0  # a subnormal outside it
    assert mode() == before
    ds = hlcreep.creep(0.4, 0.26, dsigma=0.18, t_end=1e6, stop_on_arrest=False, rtol=1e-5,
                       estimate_error=False)
    assert mode() == before  # the kernel restored the caller's mode
    P = ds.P_final.values
    # no subnormal state survives (the run without the mode held 153 of its 512 cells
    # subnormal at t = 1e6), though the tail beyond the layer reaches down to it
    assert np.all((P == 0.0) | (np.abs(P) >= np.finfo(float).tiny))
    assert np.any((P != 0.0) & (np.abs(P) < 1e-280))


def test_subthreshold_tail_keeps_its_power_law_under_the_flush():
    """With the cells beyond the layer flushed to zero (subnormals, or below P_TINY) the
    sub-threshold rate still decays like t^-2 (docs/model.md: exponent -2.00 +- 0.01
    by t = 1e4) and mass stays exact."""
    ds = hlcreep.creep(0.4, 0.26, dsigma=0.18, t_end=1e5, stop_on_arrest=False, rtol=1e-5,
                       estimate_error=False)
    t, gd = ds.t.values, ds.gdot.values
    sel = (t > 1e3) & (t < 1e5)
    slope = np.polyfit(np.log(t[sel]), np.log(gd[sel]), 1)[0]
    assert abs(slope + 2.0) < 0.02
    assert abs(float(ds.mass[-1]) - 1.0) < 1e-12
