"""Initial internal-stress distributions P0(s).

Creep starts from ``P0(s) = P0_int(s - sigma_ext)`` (the quenched distribution
shifted by the applied stress); start-up from ``P0_int`` itself.  The default
``P0_int`` is a zero-mean Gaussian of standard deviation ``s_d`` (the age proxy).
Users may supply any density: a callable of s or an array of cell averages.
"""

import numpy as np


def gaussian(s_d, center=0.0):
    """The density exp(-(s - center)^2 / (2 s_d^2)) / (s_d sqrt(2 pi)).

    The callable carries ``s_d`` and ``center`` so that its tail integrals can
    be taken in closed form (:func:`gaussian_tails`)."""
    norm = 1.0 / (s_d * np.sqrt(2.0 * np.pi))

    def density(s):
        z = (np.asarray(s, dtype=np.float64) - center) / s_d
        return norm * np.exp(-0.5 * z * z)

    density.s_d = float(s_d)
    density.center = float(center)
    return density


def gaussian_tails(mu, sd, cut=1.0):
    """(int_{|s|>cut} s P, int_{|s|>cut} P) for the normal density N(mu, sd^2).

    With a = (cut - mu)/sd and b = (cut + mu)/sd: mass beyond +cut is erfc(a/sqrt2)/2,
    below -cut erfc(b/sqrt2)/2, and the first moments add mu times those plus
    sd phi(a) and minus sd phi(b) (phi the standard normal density)."""
    from math import erfc, exp, pi, sqrt

    a = (cut - mu) / sd
    b = (cut + mu) / sd
    ma = 0.5 * erfc(a / sqrt(2.0))
    mb = 0.5 * erfc(b / sqrt(2.0))
    phi = lambda z: exp(-0.5 * z * z) / sqrt(2.0 * pi)  # noqa: E731
    return mu * (ma + mb) + sd * (phi(a) - phi(b)), ma + mb


def gaussian_cell_averages(faces, mu, sd):
    """Exact cell averages (Phi(z_r) - Phi(z_l)) / h of N(mu, sd^2) on cells with ``faces``.

    Right of mu the difference is taken of upper tails, Q(z_l) - Q(z_r), left of
    it of lower tails, so that neither tail loses digits to cancellation."""
    from scipy.special import ndtr

    z = (np.asarray(faces, dtype=np.float64) - mu) / sd
    zl, zr = z[:-1], z[1:]
    right = zl + zr > 0.0
    mass = np.where(right, ndtr(-zl) - ndtr(-zr), ndtr(zr) - ndtr(zl))
    return mass / np.diff(faces)


def cell_averages(grid, density, shift=0.0, sigma_c=1.0):
    """Normalised cell averages of an initial density on ``grid``.

    ``density`` is None (not allowed here), a callable ``P(s)`` in user stress
    units — evaluated at ``s - shift`` — or an array of cell averages on the
    grid.  Negative values, NaN/inf and zero mass are refused with a ValueError;
    the result is normalised to unit mass.
    """
    if callable(density) and hasattr(density, "s_d") and hasattr(density, "center"):
        # the default Gaussian: exact cell averages from the normal CDF
        P = gaussian_cell_averages(grid.faces, (shift + density.center) / sigma_c,
                                   density.s_d / sigma_c)
    elif callable(density):
        P = grid.cell_average(lambda s: density(s * sigma_c - shift) * sigma_c)
    else:
        P = np.array(density, dtype=np.float64)
        if P.shape != (grid.n_cells,):
            raise ValueError(
                f"initial density array has shape {P.shape}, expected ({grid.n_cells},) "
                "cell averages on the solver grid (pass a callable to let hlcreep average it)")
    if not np.all(np.isfinite(P)):
        raise ValueError("initial density contains NaN or inf")
    if np.any(P < 0):
        raise ValueError(f"initial density is negative somewhere (min {P.min():.3g})")
    mass = float(np.sum(P * grid.h))
    if not mass > 0:
        raise ValueError("initial density has zero mass on the domain")
    return P / mass
