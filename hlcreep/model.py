"""The Hébraud–Lequeux model parameters and input validation.

    dP/dt = -G0 gdot dP/ds - (1/tau) theta(|s| - sigma_c) P + Gamma delta(s) + D d2P/ds2   (paper Eq. 1)
    Gamma = (1/tau) int_{|s|>sigma_c} P ds,   D = alpha Gamma                                  (paper Eq. 2)
    creep:   gdot = 1/(tau G0) int_{|s|>sigma_c} s P ds                                        (paper Eq. 3)

``alpha`` carries units of stress squared, so the dimensionless coupling is
``alpha / sigma_c**2``; with the defaults sigma_c = G0 = tau = 1 it is alpha itself.
The solvers work in units sigma_c = G0 = tau = 1; :class:`HLModel` converts.
"""

import math
from dataclasses import dataclass


def check_finite(name, value, *, positive=False, nonnegative=False):
    """Return ``float(value)`` or raise a ValueError that names the parameter.

    Strings and booleans are refused (``float("0.3")`` and ``float(True)`` would
    pass): a quoted number in a config or a flag in the wrong place is a mistake
    to report, not to run."""
    if isinstance(value, (str, bytes, bool)) or type(value).__name__ == "bool_":
        raise ValueError(f"{name} must be a real number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if positive and v <= 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    if nonnegative and v < 0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return v


@dataclass(frozen=True)
class HLModel:
    """Parameters of the HL model, in user units.

    Parameters
    ----------
    alpha : float
        The mechanical coupling (units of stress squared); ``alpha / sigma_c**2``
        is the dimensionless coupling, below 1/2 the model has a yield stress.
    sigma_c : float, default 1
        The local yield threshold.
    G0 : float, default 1
        The shear modulus.
    tau : float, default 1
        The plastic time (sites beyond the threshold yield at rate ``1/tau``).

    Raises
    ------
    ValueError
        A parameter that is not a finite positive number.

    Examples
    --------
    >>> from hlcreep import HLModel
    >>> HLModel(0.3 * 120.0**2, sigma_c=120.0, G0=1500.0, tau=0.8).alpha_reduced
    0.3
    """

    alpha: float
    sigma_c: float = 1.0
    G0: float = 1.0
    tau: float = 1.0

    def __post_init__(self):
        for name in ("sigma_c", "G0", "tau"):
            object.__setattr__(self, name, check_finite(name, getattr(self, name), positive=True))
        object.__setattr__(self, "alpha", check_finite("alpha", self.alpha, positive=True))

    @property
    def alpha_reduced(self):
        """Dimensionless coupling alpha / sigma_c**2 (yield stress exists below 1/2)."""
        return self.alpha / self.sigma_c**2

    def require_yield_stress(self):
        """Raise unless 0 < alpha/sigma_c^2 < 1/2, where a dynamic yield stress exists."""
        if not self.alpha_reduced < 0.5:
            raise ValueError(
                f"alpha = {self.alpha!r} (alpha/sigma_c^2 = {self.alpha_reduced:g}) must be < 1/2 "
                "for a yield stress to exist; dsigma = sigma_ext - sigma_y is undefined")

    # unit conversions between user units and the solver's (sigma_c = G0 = tau = 1)
    @property
    def rate_unit(self):
        """One dimensionless strain rate in user units: sigma_c / (G0 tau)."""
        return self.sigma_c / (self.G0 * self.tau)

    @property
    def strain_unit(self):
        return self.sigma_c / self.G0

    def attrs(self):
        return {"alpha": self.alpha, "sigma_c": self.sigma_c, "G0": self.G0, "tau": self.tau}
