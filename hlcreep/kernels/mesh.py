"""Mesh widths and exact Gaussian cell averages (numba).

Both run once per solve, on every solve: in Python their per-cell loops cost
~0.1 ms each on a default mesh of ~400 cells, a tenth of a default creep run
(measured), so they are compiled here and :mod:`hlcreep.grid` and
:mod:`hlcreep.initial` call them.
"""

import math

import numpy as np
from numba import njit

_SQRT_HALF = math.sqrt(0.5)


@njit(cache=True)
def geometric_widths(length, h_end, ratio, h_cap, near, h_far):
    """Widths w_0 = h_end, w_{k+1} = min(w_k ratio, cap) of cells that cover
    ``length`` from a segment's end, cap = h_cap while the cells so far span less
    than ``near``, then h_far; returned from the segment's start to its end.
    The last cell may overshoot the segment (the caller rescales the widths)."""
    # element loops, not slice assignment and a reversed view: numba lowers those
    # through its generic broadcasting code, 3 s of compilation here (measured)
    out = np.empty(64)
    n = 0
    total = 0.0
    w = h_end
    while total < length:
        if n == out.shape[0]:
            grown = np.empty(2 * n)
            for i in range(n):
                grown[i] = out[i]
            out = grown
        out[n] = w
        total += w
        n += 1
        w = min(w * ratio, h_cap if total < near else h_far)
    widths = np.empty(n)
    for i in range(n):
        widths[i] = out[n - 1 - i]
    return widths


@njit(cache=True)
def gaussian_cell_averages(faces, mu, sd, out):
    """Cell averages (Phi(z_r) - Phi(z_l)) / h of N(mu, sd^2) into ``out``
    (z = (face - mu) / sd, Phi the standard normal CDF); returns their mass
    sum h out.

    Each face's small tail T = erfc(|z| / sqrt 2) / 2 is computed once; right of
    mu a cell takes the difference of upper tails Q = 1 - Phi, left of it of lower
    tails, so that neither tail loses digits to cancellation."""
    n = faces.shape[0] - 1
    z = (faces[0] - mu) / sd
    t_l = 0.5 * math.erfc(abs(z) * _SQRT_HALF)
    z_l = z
    mass = 0.0
    for i in range(n):
        z_r = (faces[i + 1] - mu) / sd
        t_r = 0.5 * math.erfc(abs(z_r) * _SQRT_HALF)
        if z_l + z_r > 0.0:  # Q(z_l) - Q(z_r), Q(z) = T for z >= 0, else 1 - T
            q_l = t_l if z_l >= 0.0 else 1.0 - t_l
            q_r = t_r if z_r >= 0.0 else 1.0 - t_r
            m = q_l - q_r
        else:  # Phi(z_r) - Phi(z_l), Phi(z) = T for z <= 0, else 1 - T
            p_l = t_l if z_l <= 0.0 else 1.0 - t_l
            p_r = t_r if z_r <= 0.0 else 1.0 - t_r
            m = p_r - p_l
        h = faces[i + 1] - faces[i]
        out[i] = m / h
        mass += m
        z_l, t_l = z_r, t_r
    return mass
