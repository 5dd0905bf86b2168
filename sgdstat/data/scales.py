"""The scales on which the Gaussian likelihoods and their simulated noise are Gaussian.

A likelihood kind (:data:`sgdstat.fit.likelihood.KINDS`) compares data and model after a
variance-stabilising transform ``T`` of BRDF values: the cube root (``gaussian_cbrt``,
``student_t_cbrt``) or ``ln(1 + v cos theta_i)`` (``gaussian_log``, Loew et al. 2012).
The fits, the sampler, the predictive bands and the synthetic noise
(:class:`sgdstat.data.synth.NoiseModel`) all use this one definition.
"""

from __future__ import annotations

import numpy as np

from sgdstat.backend import NUMPY

__all__ = ["transform", "inverse_transform"]


def transform(kind: str, v, cos_i, xp=NUMPY):
    """The kind's variance-stabilising transform ``T(v)`` of BRDF values ``v`` (1/sr).

    ``ln(1 + v cos theta_i)`` for ``"gaussian_log"``, else ``cbrt(v)``; ``cos_i``
    broadcasts against ``v`` (unused by the cube-root kinds).
    """
    if kind == "gaussian_log":
        return xp.log1p(v * cos_i)
    return xp.cbrt(v)


def inverse_transform(kind: str, t, cos_i):
    """BRDF values (1/sr) of transformed values ``t``: the inverse of :func:`transform`.

    ``expm1(t) / cos_i`` for ``"gaussian_log"``, else ``t^3`` (NumPy).
    """
    return np.expm1(t) / cos_i if kind == "gaussian_log" else np.asarray(t) ** 3
