"""The Shifted Gamma Distribution model (Bagher, Soler & Holzschuch, EGSR 2012).

Lobe ``alpha, p``: ``D`` from :func:`sgdstat.models.sgd.sgd_D`, ``G1`` from the smooth table
:func:`sgdstat.models.sgd_table_cache.sgd_G1_smooth` (both imported on first use: they pull in
SciPy and CasADi), and the derived normalisation ``K = sgd_K(alpha, p)``.
"""

from __future__ import annotations

import numpy as np

from sgdstat.models.distributions import Distribution
from sgdstat.models.spec import ModelSpec

__all__ = ["SGDDistribution", "SPEC", "half_max_slope2"]


class SGDDistribution(Distribution):
    """Shifted Gamma lobe with ``alpha, p`` (Bagher et al. 2012)."""

    name = "sgd"
    lobe_names = ("alpha", "p")
    roughness_name = "alpha"

    def _D(self, theta_m, alpha, p, *, xp):
        from sgdstat.models.sgd import sgd_D

        return sgd_D(theta_m, alpha, p, xp=xp)

    def _G1(self, theta, alpha, p, *, xp):
        from sgdstat.models.sgd_table_cache import sgd_G1_smooth

        return sgd_G1_smooth(theta, alpha, p, xp=xp)


def half_max_slope2(alpha: float, p: float) -> float:
    """Squared slope ``x = tan^2 theta_m`` where the SGD ``P22`` falls to half its peak.

    ``P22(x) / P22(0) = exp(-x / alpha) (1 + x / alpha^2)^-p`` (Bagher et al. 2012,
    supplemental), so ``x`` solves ``x / alpha + p log(1 + x / alpha^2) = ln 2``; it lies
    in ``(0, alpha ln 2]`` (equality for ``p = 0``).

    Parameters
    ----------
    alpha : float
        SGD ``alpha > 0``.
    p : float
        SGD ``p >= 0``.

    Returns
    -------
    float
        The half-maximum squared slope.
    """
    from scipy.optimize import brentq

    ln2 = np.log(2.0)
    top = alpha * ln2
    if p == 0:
        return top

    def excess(x):
        return x / alpha + p * np.log1p(x / alpha**2) - ln2

    return brentq(excess, 0.0, top, xtol=1e-15 * top, rtol=4 * np.finfo(float).eps)


def _K(params):
    from sgdstat.models.sgd import sgd_K

    return sgd_K(params["alpha"], params["p"])


SPEC = ModelSpec(
    distribution=SGDDistribution(),
    bounds={"alpha": (1e-6, 2.0), "p": (0.0, 4.0)},
    log_scale=frozenset({"alpha"}),
    priors={"alpha": {"dist": "loguniform", "low": 1e-6, "high": 2.0},
            "p": {"dist": "uniform", "low": 0.0, "high": 4.0}},
    start_grid={"alpha": (1e-4, 1e-3, 1e-2, 0.1, 0.5), "p": (0.1, 0.5, 1.0)},
    from_sgd=lambda alpha, p: {"alpha": float(alpha), "p": float(p)},
    style={"color": "#222", "ls": "-", "lw": 1.4},
    derived={"K": _K},
    g1_table=True,
    g1_approximation=True,
)
"""SGD: ``alpha`` in ``[1e-6, 2]`` (log scale), ``p`` in ``[0, 4]``; the G1 table covers
that box (:data:`sgdstat.models.sgd_table.DEFAULT_SPEC`)."""
