"""sgdstat: statistical calibration of microfacet BRDFs (Bagher et al. 2012 SGD, Beckmann, GGX).

Top-level re-exports: :func:`g1_approx`, :func:`g1_theta0` (seed G1 approximation),
:func:`brdf`, :func:`get_distribution`, and ``sgd_K``, ``sgd_G1`` from
:mod:`sgdstat.models.sgd` (imported on first access).
"""

from sgdstat._lazy import lazy_exports
from sgdstat.models.g1_approx import g1_approx, g1_theta0

__version__ = "0.1.0"

__all__ = [
    "g1_approx",
    "g1_theta0",
    "sgd_K",
    "sgd_G1",
    "brdf",
    "brdf_dirs",
    "get_distribution",
]

__getattr__ = lazy_exports(__name__, {
    "sgd_K": "models.sgd",
    "sgd_G1": "models.sgd",
    "brdf": "models.cook_torrance",
    "brdf_dirs": "models.cook_torrance",
    "get_distribution": "models.distributions",
})
