"""Moving a density between meshes and along the stress axis (numba).

An imposed stress step is instantaneous on the scale of tau (no site yields
during it), so every local stress moves by the step: P(s) -> P(s - dsigma)
(docs/model.md, "Loading programs").  On a finite-volume mesh that is a conservative
remap of the piecewise-linear reconstruction of P from the shifted cells onto
the mesh (mass exact), followed by a sub-cell shift that puts the discrete mean
exactly on its target (the remap alone moves it by O(h^2 P'')).  The same remap
carries a stored final state onto another mesh when a run is continued.
"""

import numpy as np
from numba import njit

from .operators import FM


#: negative values down to this fraction of max |P| are round-off: the sub-cell shift
#: may create or deepen them (far below the solver's negativity tolerance, 1e-12)
ROUNDOFF_NEGATIVE = 1.0e-15


@njit(cache=True, fastmath=FM, inline="always")
def _minmod(a, b):
    if a * b <= 0.0:
        return 0.0
    return a if abs(a) < abs(b) else b


@njit(cache=True, fastmath=FM)
def remap(src_faces, P, dst_faces, out):
    """Cell averages on ``dst_faces`` of the piecewise-linear reconstruction of the
    cell averages ``P`` on ``src_faces`` (minmod slopes: the reconstruction stays
    between neighbouring averages, so it is >= 0 where P is).

    Exact for mass: every overlap of a source and a destination cell is
    integrated in closed form, int_a^b [P_i + m_i (s - x_i)] ds.  Mass outside the
    destination domain is dropped; returns the mass that arrived (sum h out).
    """
    ns = P.shape[0]
    nd = dst_faces.shape[0] - 1
    slope = np.zeros(ns)
    for i in range(1, ns - 1):
        xl = 0.5 * (src_faces[i - 1] + src_faces[i])
        xc = 0.5 * (src_faces[i] + src_faces[i + 1])
        xr = 0.5 * (src_faces[i + 1] + src_faces[i + 2])
        slope[i] = _minmod((P[i] - P[i - 1]) / (xc - xl), (P[i + 1] - P[i]) / (xr - xc))
    for j in range(nd):
        out[j] = 0.0
    i = 0
    j = 0
    while i < ns and j < nd:
        a = max(src_faces[i], dst_faces[j])
        b = min(src_faces[i + 1], dst_faces[j + 1])
        if b > a:
            xc = 0.5 * (src_faces[i] + src_faces[i + 1])
            out[j] += P[i] * (b - a) + 0.5 * slope[i] * ((b - xc) ** 2 - (a - xc) ** 2)
        if src_faces[i + 1] < dst_faces[j + 1]:
            i += 1
        else:
            j += 1
    mass = 0.0
    for j in range(nd):
        h = dst_faces[j + 1] - dst_faces[j]
        mass += out[j]
        out[j] /= h
    return mass


@njit(cache=True, fastmath=FM)
def subcell_shift(P, x, h, delta, tmp):
    """Shift P by a sub-cell distance so that its discrete mean sum h x P moves by
    exactly ``delta``; returns False (P untouched) if it would make P negative
    anywhere beyond round-off (``ROUNDOFF_NEGATIVE`` of max |P|), or a negative value
    beyond it more negative.

    One upwind transport step of a uniform velocity: P_i -= e (F_{i+1/2} - F_{i-1/2})
    / h_i with the upwind face value (F_{j+1/2} = P_j for delta > 0, -P_{j+1} for
    delta < 0, zero at the walls) moves the mean by e sum_j |F_{j+1/2}| (x_{j+1} - x_j),
    so e is chosen to make that delta.  Mass is exact (flux form).
    """
    n = P.shape[0]
    acc = 0.0
    top = 0.0
    for j in range(n - 1):
        acc += (P[j] if delta > 0.0 else P[j + 1]) * (x[j + 1] - x[j])
    for j in range(n):
        top = max(top, abs(P[j]))
    if not acc > 0.0:
        return delta == 0.0
    e = abs(delta) / acc
    # round-off-level values (a steady flow at alpha 0.05 keeps ~100 cells at -6e-21 of
    # max P 0.44) may move by round-off: refusing every new negative value there left the
    # mean unprojected for whole runs, which drifted by 3e-7 over t = 1e9 (measured)
    floor = -ROUNDOFF_NEGATIVE * top
    for i in range(n):
        if delta > 0.0:
            inflow = P[i - 1] if i > 0 else 0.0
            outflow = P[i] if i < n - 1 else 0.0
        else:
            inflow = P[i + 1] if i < n - 1 else 0.0
            outflow = P[i] if i > 0 else 0.0
        tmp[i] = P[i] + e * (inflow - outflow) / h[i]
        if tmp[i] < floor and tmp[i] < P[i]:  # a new or deeper negative value
            return False
    for i in range(n):
        P[i] = tmp[i]
    return True


@njit(cache=True, fastmath=FM)
def discrete_mean(P, x, h):
    s = 0.0
    for i in range(P.shape[0]):
        s += h[i] * x[i] * P[i]
    return s


@njit(cache=True, fastmath=FM)
def elastic_step(P, faces, x, h, dsigma, tmp, tmp2):
    """P(s) -> P(s - dsigma) on the mesh, with mass and the new discrete mean
    (old mean + dsigma) exact to round-off.  Returns 0 on success, 1 if mass left
    the domain, 2 if the mesh cannot carry the shifted mean (a density narrower
    than its cells).

    The remap R(d) of the reconstruction shifted by d moves the mean by d + O(h^2);
    with e = target - mean(R(dsigma)), the convex combination
    (1 - l) R(dsigma) + l R(dsigma + 2 e), l chosen to hit the target (l ~ 1/2,
    the mean of R is linear in its argument to O(h^2)), has the exact mean, unit
    mass and P >= 0, since both members do.
    """
    n = P.shape[0]
    target = discrete_mean(P, x, h) + dsigma
    mass0 = 0.0
    for i in range(n):
        mass0 += h[i] * P[i]
    mass = remap(faces + dsigma, P, faces, tmp)
    # mass lost through a wall (beyond round-off) is a step the domain cannot take;
    # the round-off of the overlap sums (~1e-13 on 1e6 cells) is taken out exactly
    if abs(mass - mass0) > 1e-10 * mass0:
        return 1
    for i in range(n):
        tmp[i] *= mass0 / mass
    m1 = discrete_mean(tmp, x, h)
    e = target - m1
    if abs(e) > 1e-15 * max(1.0, abs(target)):
        remap(faces + dsigma + 2.0 * e, P, faces, tmp2)
        m2 = discrete_mean(tmp2, x, h)
        lam = e / (m2 - m1) if m2 != m1 else -1.0
        if not 0.0 <= lam <= 1.0:
            return 2
        for i in range(n):
            tmp[i] = (1.0 - lam) * tmp[i] + lam * tmp2[i]
        d = target - discrete_mean(tmp, x, h)
        if abs(d) > 1e-12 * max(1.0, abs(target)):
            return 2
    for i in range(n):
        P[i] = tmp[i]
    return 0
