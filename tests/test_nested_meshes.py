"""Nested meshes: the coarser meshes of an extrapolated run of imposed stress are the
finest mesh's cells merged, and the extrapolated mesh error is then fourth order."""

import numpy as np
import pytest

import hlcreep as h
from hlcreep import extrapolation as ex
from hlcreep import runner
from hlcreep.grid import Grid
from hlcreep.kernels import program as kp
from hlcreep.program import Stress


def _segments(g):
    """Cell counts of (0, 1), of the near field (1, 1 + near) and of the far field."""
    pos = g.faces[g.faces >= 0.0]
    k = int(np.flatnonzero(pos == 1.0)[0])
    j = max(k + 1, min(int(np.searchsorted(pos, 1.0 + g.near - 1e-12 * g.L)), pos.size - 1))
    return k, j - k, pos.size - 1 - j


@pytest.mark.parametrize("h_zero", [None, 2e-3])
def test_a_nestable_mesh_holds_multiples_and_changes_only_its_longest_run(h_zero):
    g = Grid.graded(L=15.0, h_min=1e-4, ratio=1.05, h_in=5e-3, h_out=2e-2, h_zero=h_zero,
                    near=4.0, h_far=0.3)
    n = g.nestable(4)
    assert all(c % 4 == 0 for c in _segments(n)[:2])
    assert all(0 <= cn - c < 4 for cn, c in zip(_segments(n), _segments(g)))
    # the far field keeps its cells, on the nestable mesh and on every coarser one
    far = lambda m: np.diff(m.faces[m.faces >= 1.0 + g.near - 1e-12])  # noqa: E731
    assert _segments(n)[2] > 0
    for k in (1, 2, 4):
        assert np.allclose(far(n.coarsened(k))[-_segments(n)[2]:], far(g)[-_segments(g)[2]:],
                           rtol=1e-12, atol=0.0)
    assert np.array_equal(n.faces, -n.faces[::-1])
    for s in (-15.0, -1.0, 0.0, 1.0, 15.0):
        assert s in n.faces
    # the cells at sigma_c, the absorbing layer's, are untouched
    i1 = int(np.flatnonzero(g.faces == 1.0)[0])
    j1 = int(np.flatnonzero(n.faces == 1.0)[0])
    assert np.allclose(np.diff(n.faces[j1 - 30:j1 + 30]), np.diff(g.faces[i1 - 30:i1 + 30]),
                       rtol=1e-9, atol=0.0)
    # inside, the longest run of equal widths took the cells, widths within 1 %
    w_g, w_n = np.diff(g.faces), np.diff(n.faces)
    assert w_n[np.abs(n.x) < 1.0].max() == pytest.approx(w_g[np.abs(g.x) < 1.0].max(), rel=0.01)
    assert n.nestable(4).faces.size == n.faces.size  # already nestable: unchanged


def test_a_coarsened_mesh_merges_the_cells_of_each_segment():
    g = Grid.graded(L=15.0, h_min=2e-4, ratio=1.04, h_in=0.01, h_out=0.03).nestable(4)
    c2, c4 = g.coarsened(2), g.coarsened(4)
    assert c2.n_cells * 2 == g.n_cells and c4.n_cells * 4 == g.n_cells
    assert np.isin(c2.faces, g.faces).all() and np.isin(c4.faces, c2.faces).all()
    assert np.array_equal(c2.coarsened(2).faces, c4.faces)
    assert c2.h_min == pytest.approx(2 * g.h_min, rel=0.05)
    assert c2.ratio == pytest.approx(g.ratio ** 2)
    assert g.coarsened(1) is g
    odd = Grid.graded(L=15.0, h_min=2e-4, ratio=1.04, h_in=0.01, h_out=0.03)
    if any(c % 4 for c in _segments(odd)):
        with pytest.raises(ValueError, match="nestable"):
            odd.coarsened(4)
    with pytest.raises(ValueError, match="mirror-symmetric"):
        Grid.from_faces(np.array([-3.0, -1.0, 0.0, 1.0, 2.0, 3.0])).coarsened(2)


def test_an_extrapolated_creep_run_is_nested_and_other_programs_are_not():
    run = h.creep(0.3, 0.28, dsigma=0.2, t_end=5.0, tol=1e-5)
    cells = run.attrs["extrapolation_n_cells"]
    assert run.attrs["extrapolation_nested"] == 1
    # merged cells halve from level to level; the far field's are on every level
    assert cells[0] - cells[1] == 2 * (cells[1] - cells[2]) == 4 * (cells[2] - cells[4]) > 0
    assert cells[2] == cells[3]
    start = h.startup(0.3, 0.3, 0.1, strain_end=0.5, tol=1e-5)
    assert start.attrs["extrapolation_nested"] == 0
    # other programs of imposed stress keep the mesh policy's meshes (a recovery's decaying
    # recoil was estimated 3x low on nested ones)
    rec = h.recovery(0.3, 0.28, 0.62, 2.0, 5.0, tol=1e-5)
    assert rec.attrs["extrapolation_nested"] == 0 and rec.attrs["extrapolation_n_cells"].size == 4


def _creep_levels(scales, nested, rtol=1e-10):
    """gdot(t) of a short creep (benchmark case a to t = 5) on the meshes of the given
    scales, each the finest of an extrapolated family (nested: merged cells), Rodas4."""
    a, s_d, dsigma = 0.3, 0.28, 0.2
    sig = h.yield_stress(a) + dsigma
    t = np.geomspace(1e-2, 5.0, 120)
    plan = runner.prepare(a, h.Gaussian(s_d, sig), [Stress(sig, 5.0)], rtol=rtol, times=t)
    out = {}
    for s, k in scales:
        raw = plan.solve(rtol, scale=s, coarsen=k, snapshots=False, keep_negative=True,
                         method="rodas4", nested=nested)
        runner._project_outputs(raw, plan.solve.kstages_at(rtol), plan.solve.reinject)
        out[(s, k)] = raw.diag[:, kp.DIAG_FIELDS.index("gdot")]
    return out


def _extrapolated(y, s):
    fine, mid = y[(s, 1.0)], y[(s, 2.0)]
    return fine + (fine - mid) / 3.0


def test_on_nested_meshes_the_extrapolated_mesh_error_is_fourth_order():
    """Against the extrapolation at mesh scale 0.05, X_1 at scales 0.4 and 0.2 (levels
    s, 2s): its error falls ~16x per halving (here 14.5x; 15-17x on the benchmark's creep
    points at rtol 1e-9, to t = 25-800), and |X_2 - X_1| / 15 estimates it (here to 1.00).
    The mesh policy's own coarser meshes (not nested) leave it 147x larger here."""
    levels = [(0.4, 1.0), (0.4, 2.0), (0.2, 1.0), (0.2, 2.0), (0.2, 4.0), (0.05, 1.0),
              (0.05, 2.0)]
    nested = _creep_levels(levels, nested=True)
    ref = _extrapolated(nested, 0.05)
    err = lambda y: float(np.max(np.abs(y - ref) / np.abs(ref)))  # noqa: E731
    e4, e2 = err(_extrapolated(nested, 0.4)), err(_extrapolated(nested, 0.2))
    assert 11.0 < e4 / e2 < 25.0, (e4, e2)
    y2, y4 = nested[(0.2, 2.0)], nested[(0.2, 4.0)]
    x2 = y2 + (y2 - y4) / 3.0
    estimate = float(np.max(np.abs(x2 - _extrapolated(nested, 0.2)) / np.abs(ref)))
    estimate /= ex.RODAS4.mesh_divisor
    assert ex.RODAS4.mesh_divisor == 15.0
    assert 0.5 < estimate / e2 < 2.0, (estimate, e2)
    family = _creep_levels([(0.2, 1.0), (0.2, 2.0)], nested=False)
    assert err(_extrapolated(family, 0.2)) > 10.0 * e2


@pytest.mark.parametrize("threads", [1, 2])
def test_after_a_refinement_for_negativity_the_coarser_meshes_merge_the_refined_one(
        monkeypatch, threads):
    """The finest run halves every width when its density goes negative; its width alone
    rebuilt the unhalved mesh, and the combination mixed meshes that did not nest (an
    oscillating stress at tol 1e-5: 3.4e-2 off, estimated 6.3e-6).  Forced here on the
    finest run's first attempt: on one thread or two, every coarser mesh merges the
    halved one's cells."""
    from hlcreep import solver

    calls, negativity = [0], solver.negativity

    def first_negative(raw):
        calls[0] += 1
        return -1.0 if calls[0] == 1 else negativity(raw)

    monkeypatch.setattr(solver, "negativity", first_negative)
    grids, call = [], runner._Solve.__call__

    def spy(self, rtol, coarsen=1.0, **kw):
        raw = call(self, rtol, coarsen=coarsen, **kw)
        grids.append((coarsen, raw.grid))
        return raw

    monkeypatch.setattr(runner._Solve, "__call__", spy)
    run = h.creep(0.3, 0.28, dsigma=0.2, t_end=5.0, tol=1e-5, threads=threads)
    assert run.attrs["extrapolation_nested"] == 1
    # one attempt, the halved one (unnested, the combination missed tol and a second
    # attempt on an unhalved mesh followed)
    assert run.attrs["tol_attempts"] == 1 and run.attrs["mesh_refinements"] == 1
    cells = run.attrs["extrapolation_n_cells"]
    assert cells[0] - cells[1] == 2 * (cells[1] - cells[2]) == 4 * (cells[2] - cells[4])
    fine = [g for c, g in grids if c == 1.0][-1]
    for c in (2.0, 4.0, 8.0):
        coarse = [g for k, g in grids if k == c][-1]
        assert np.isin(coarse.faces, fine.faces).all(), c
        assert np.array_equal(coarse.faces, fine.coarsened(int(c)).faces), c
