"""The Beckmann model: lobe ``m`` (RMS slope), :mod:`sgdstat.models.beckmann`."""

from __future__ import annotations

import numpy as np

from sgdstat.models.beckmann import beckmann_D, beckmann_G1
from sgdstat.models.distributions import Distribution
from sgdstat.models.spec import ModelSpec

__all__ = ["BeckmannDistribution", "SPEC"]


class BeckmannDistribution(Distribution):
    """Beckmann lobe with RMS slope ``m``."""

    name = "beckmann"
    lobe_names = ("m",)
    roughness_name = "m"

    def _D(self, theta_m, m, *, xp):
        return beckmann_D(theta_m, m, xp=xp)

    def _G1(self, theta, m, *, xp):
        return beckmann_G1(theta, m, xp=xp)


def _from_sgd(alpha, p):
    """``P22 ~ exp(-x / m^2)`` at half maximum where SGD's is: ``m = sqrt(x_half / ln 2)``
    (exactly the SGD lobe for ``p = 0``, SGD with ``p = 0`` being Beckmann with
    ``m^2 = alpha``)."""
    from sgdstat.models.specs.sgd import half_max_slope2

    return {"m": float(np.sqrt(half_max_slope2(float(alpha), float(p)) / np.log(2.0)))}


SPEC = ModelSpec(
    distribution=BeckmannDistribution(),
    bounds={"m": (1e-6, 2.0)},
    log_scale=frozenset({"m"}),
    priors={"m": {"dist": "loguniform", "low": 1e-4, "high": 2.0}},
    start_grid={"m": (0.005, 0.015, 0.04, 0.1, 0.25, 0.6)},
    from_sgd=_from_sgd,
    style={"color": "#e67e22", "ls": "--", "lw": 1.2},
    mitsuba=True,
)
