"""The GGX model: lobe ``alpha`` (roughness), :mod:`sgdstat.models.ggx`."""

from __future__ import annotations

import numpy as np

from sgdstat.models.distributions import Distribution
from sgdstat.models.ggx import ggx_D, ggx_G1
from sgdstat.models.spec import ModelSpec

__all__ = ["GGXDistribution", "SPEC"]


class GGXDistribution(Distribution):
    """GGX lobe with roughness ``alpha``."""

    name = "ggx"
    lobe_names = ("alpha",)
    roughness_name = "alpha"

    def _D(self, theta_m, alpha, *, xp):
        return ggx_D(theta_m, alpha, xp=xp)

    def _G1(self, theta, alpha, *, xp):
        return ggx_G1(theta, alpha, xp=xp)


def _from_sgd(alpha, p):
    """``P22 ~ (1 + x / alpha^2)^-2`` at half maximum where SGD's is:
    ``alpha = sqrt(x_half / (sqrt 2 - 1))``."""
    from sgdstat.models.specs.sgd import half_max_slope2

    x_half = half_max_slope2(float(alpha), float(p))
    return {"alpha": float(np.sqrt(x_half / (np.sqrt(2.0) - 1.0)))}


SPEC = ModelSpec(
    distribution=GGXDistribution(),
    bounds={"alpha": (1e-6, 2.0)},
    log_scale=frozenset({"alpha"}),
    priors={"alpha": {"dist": "loguniform", "low": 1e-6, "high": 2.0}},
    start_grid={"alpha": (0.005, 0.015, 0.04, 0.1, 0.25, 0.6)},
    from_sgd=_from_sgd,
    style={"color": "#8e44ad", "ls": "-.", "lw": 1.2},
    mitsuba=True,
)
