"""Linear viscoelastic response of the HL model about its rest state, in the
frequency domain (independent of any time stepping).

For alpha > 1/2 the rest state is stationary with D > 0.  A small oscillatory
rate gdot = Re(g e^{i omega t}) perturbs it, P = P_st + Re(p e^{i omega t}); to
first order the finite-volume system dP/dt = f(P, gdot) gives

    (i omega I - T - u b^T) p = g a,     T = D_st Diff - Theta,   u = alpha Diff P_st + e0,

with Diff the diffusion per unit D, Theta the sink (1/tau beyond sigma_c), b the
yielded mass (Gamma = b.P), e0 the re-injection at s = 0 and a = df/dgdot the
advection of the rest state (-dP_st/ds): the perturbation of Gamma enters
through the diffusion of P_st and the re-injection.  The stress is
sigma = (h x).p and the strain g / (i omega), so

    G*(omega) = G' + i G'' = i omega (h x).(i omega I - T - u b^T)^{-1} a.

The rest state itself solves T P = -Gamma e0 (the rank-one term is the
re-injection), so P_st is proportional to T^{-1} e0, normalised to unit mass,
at the D that satisfies D = alpha b.P_st (a root find in one variable).

Everything is assembled here from the mesh alone (the finite-volume
discretisation of the kernel, written independently of it) and solved with
banded LU (:func:`scipy.linalg.solve_banded`) plus the Sherman-Morrison formula
for the rank-one term.  Units: G0 = tau = sigma_c = 1 (multiply G by G0 and
omega by 1/tau).
"""

import numpy as np
from scipy.linalg import solve_banded
from scipy.optimize import brentq


class _Mesh:
    """The finite-volume pieces on a mesh with the given faces."""

    def __init__(self, faces):
        f = np.asarray(faces, dtype=np.float64)
        self.x = 0.5 * (f[1:] + f[:-1])
        self.h = np.diff(f)
        n = self.x.size
        dx = np.diff(self.x)
        self.wm = self.h[:-1] / (self.h[:-1] + self.h[1:])
        self.wp = 1.0 - self.wm
        # Diff as a banded matrix: the flux (P_j - P_{j+1}) / dx_j through face j+1/2
        # leaves cell j and enters cell j+1
        lower = np.zeros(n)
        diag = np.zeros(n)
        upper = np.zeros(n)
        diag[:-1] -= 1.0 / (dx * self.h[:-1])
        upper[1:] = 1.0 / (dx * self.h[:-1])
        diag[1:] -= 1.0 / (dx * self.h[1:])
        lower[:-1] = 1.0 / (dx * self.h[1:])
        self.diff = (upper, diag, lower)  # ab rows for solve_banded((1, 1), ...)
        self.theta = (np.abs(self.x) > 1.0).astype(np.float64)
        self.b = self.h * self.theta
        i0p = int(np.flatnonzero((self.x > 0.0) & np.r_[True, self.x[:-1] < 0.0])[0])
        self.e0 = np.zeros(n)
        self.e0[[i0p - 1, i0p]] = 0.5 / self.h[[i0p - 1, i0p]]

    def apply_diff(self, P):
        upper, diag, lower = self.diff
        out = diag * P
        out[:-1] += upper[1:] * P[1:]
        out[1:] += lower[:-1] * P[:-1]
        return out

    def advection(self, P):
        """df/dgdot: minus the divergence of the volume-weighted face values of P."""
        F = self.wm * P[:-1] + self.wp * P[1:]
        out = np.zeros_like(P)
        out[:-1] -= F / self.h[:-1]
        out[1:] += F / self.h[1:]
        return out

    def banded(self, D, shift=0.0):
        """shift I - (D Diff - Theta) in the row layout of solve_banded((1, 1), ...)."""
        upper, diag, lower = self.diff
        ab = np.zeros((3, self.x.size), dtype=np.result_type(shift, np.float64))
        ab[0] = -D * upper
        ab[1] = shift - D * diag + self.theta
        ab[2] = -D * lower
        return ab


def rest_state(alpha, faces):
    """Discrete rest state (P_st, D_st) on the mesh with these faces (alpha > 1/2)."""
    if not alpha > 0.5:
        raise ValueError(f"alpha must exceed 1/2 for a rest state with D > 0, got {alpha!r}")
    m = _Mesh(faces)

    def state(D):
        # T P = -Gamma e0  <=>  (Theta - D Diff) P = Gamma e0
        P = solve_banded((1, 1), m.banded(D), m.e0)
        return P / float(m.h @ P)

    def mismatch(D):
        return D - alpha * float(m.b @ state(D))

    r = (-1.0 + np.sqrt(1.0 + 4.0 * (alpha - 0.5))) / 2.0  # the continuum's sqrt(D)
    D = brentq(mismatch, 0.5 * r * r, 2.0 * r * r, xtol=1e-16, rtol=1e-14)
    return state(D), D, m


def complex_modulus(alpha, omega, faces):
    """G*(omega) = G' + i G'' of the linear response about the rest state (see the
    module docstring), for an array of omega; ``faces``: the mesh (units sigma_c)."""
    P, D, m = rest_state(alpha, faces)
    u = alpha * m.apply_diff(P) + m.e0
    a = m.advection(P)
    lx = m.h * m.x
    out = []
    for w in np.atleast_1d(np.asarray(omega, dtype=np.float64)):
        ab = m.banded(D, shift=1j * w)  # i omega I - T
        y = solve_banded((1, 1), ab, a.astype(np.complex128))
        z = solve_banded((1, 1), ab, u.astype(np.complex128))
        p = y + z * (m.b @ y) / (1.0 - m.b @ z)  # Sherman-Morrison for - u b^T
        out.append(1j * w * (lx @ p))
    return np.array(out)
