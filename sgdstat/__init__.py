"""sgdstat: statistical calibration of microfacet BRDFs (Bagher et al. 2012 SGD, Beckmann, GGX).

Top-level re-exports: :func:`g1_approx`, :func:`g1_theta0` (seed G1 approximation),
:func:`brdf`, :func:`get_distribution`, and ``sgd_K``, ``sgd_G1`` from
:mod:`sgdstat.models.sgd` (imported on first access).
"""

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

_LAZY = {
    "sgd_K": "sgdstat.models.sgd",
    "sgd_G1": "sgdstat.models.sgd",
    "brdf": "sgdstat.models.cook_torrance",
    "brdf_dirs": "sgdstat.models.cook_torrance",
    "get_distribution": "sgdstat.models.distributions",
}


def __getattr__(name):
    """Import the re-exported names of heavier modules on first access."""
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'sgdstat' has no attribute {name!r}")
