"""Moving a density between meshes and along the stress axis (numba).

An imposed stress step is instantaneous on the scale of tau (no site yields
during it), so every local stress moves by the step: P(s) -> P(s - dsigma)
(DESIGN: the elastic step).  On a finite-volume mesh that is a conservative
remap of the piecewise-linear reconstruction of P from the shifted cells onto
the mesh (mass exact), followed by a sub-cell shift that puts the discrete mean
exactly on its target (the remap alone moves it by O(h^2 P'')).  The same remap
carries a stored final state onto another mesh when a run is continued.
"""

import numpy as np
from numba import njit

from .operators import FM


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
def subcell_shift(P, x, h, delta):
    """Shift P by a sub-cell distance so that its discrete mean sum h x P moves by
    exactly ``delta``; returns False (P untouched) if that would need more than
    half a cell anywhere mass sits.

    One upwind transport step of a uniform velocity: P_i -= e (F_{i+1/2} - F_{i-1/2})
    / h_i with the upwind face value (F_{j+1/2} = P_j for delta > 0, -P_{j+1} for
    delta < 0, zero at the walls) moves the mean by e sum_j |F_{j+1/2}| (x_{j+1} - x_j),
    so e is chosen to make that delta.  Mass is exact (flux form) and P stays
    >= 0 when e <= h_i (a convex combination of P_i and its upwind neighbour).
    """
    n = P.shape[0]
    acc = 0.0
    for j in range(n - 1):
        acc += (P[j] if delta > 0.0 else P[j + 1]) * (x[j + 1] - x[j])
    if not acc > 0.0:
        return delta == 0.0
    e = abs(delta) / acc
    for i in range(n):
        if P[i] > 0.0 and e > 0.5 * h[i]:
            return False
    if delta > 0.0:
        prev = 0.0  # flux through the left wall
        for i in range(n):
            F = P[i] if i < n - 1 else 0.0
            Pi = P[i]
            P[i] = Pi - e * (F - prev) / h[i]
            prev = Pi if i < n - 1 else 0.0
    else:
        nxt = 0.0  # flux through the right wall
        for i in range(n - 1, -1, -1):
            # leftward: face i-1/2 carries P_i out, face i+1/2 brings P_{i+1} in
            Pi = P[i]
            F_out = Pi if i > 0 else 0.0
            P[i] = Pi + e * (nxt - F_out) / h[i]
            nxt = Pi
    return True


@njit(cache=True, fastmath=FM)
def discrete_mean(P, x, h):
    s = 0.0
    for i in range(P.shape[0]):
        s += h[i] * x[i] * P[i]
    return s


@njit(cache=True, fastmath=FM)
def elastic_step(P, faces, x, h, dsigma, tmp):
    """P(s) -> P(s - dsigma) on the mesh, with mass and the new discrete mean
    (old mean + dsigma) exact to round-off.  Returns 0 on success, 1 if mass left
    the domain, 2 if the mesh cannot carry the shifted mean (a density narrower
    than its cells)."""
    n = P.shape[0]
    target = discrete_mean(P, x, h) + dsigma
    mass0 = 0.0
    for i in range(n):
        mass0 += h[i] * P[i]
    src = faces + dsigma
    mass = remap(src, P, faces, tmp)
    if abs(mass - mass0) > 1e-12 * mass0:
        return 1
    for _ in range(3):
        d = target - discrete_mean(tmp, x, h)
        if abs(d) <= 1e-15 * max(1.0, abs(target)):
            break
        if not subcell_shift(tmp, x, h, d):
            return 2
    for i in range(n):
        P[i] = tmp[i]
    return 0
