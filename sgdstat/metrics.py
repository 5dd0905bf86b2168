"""Error metrics that compare a BRDF model with measured values on the same samples.

All metrics take per-sample arrays of shape ``(n,)``: measured BRDF ``data`` (1/sr),
model BRDF ``model`` (1/sr), ``cos_i`` (cosine of the incident angle) and optional
non-negative ``weights`` (default uniform). Each is a weighted root-mean-square, so a
perfect fit gives 0 and the value does not grow with the number of samples.

* ``cbrt_rms``: RMS of ``cbrt(data) - cbrt(model)``: the cube-root scale of the paper's
  plots; also the ``error`` column of the sgdstat tables.
* ``cosine_l2``: RMS of ``(data - model) cos_i``, the cosine-weighted L2 of Ngan, Durand
  & Matusik (EGSR 2005), normalised by the total weight.
* ``log_rms``: RMS of ``ln(1 + data cos_i) - ln(1 + model cos_i)``, the log metric of
  Löw et al. (EGSR 2012).
* ``bic``: Bayesian information criterion ``k ln(n) - 2 loglike``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["cbrt_rms", "cosine_l2", "log_rms", "bic", "METRICS", "all_metrics"]


def _weighted_rms(residual, weights):
    r = np.asarray(residual, dtype=float)
    w = np.ones_like(r) if weights is None else np.asarray(weights, dtype=float)
    if r.shape != w.shape:
        raise ValueError(f"residual shape {r.shape} and weights shape {w.shape} differ")
    total = w.sum()
    if not total > 0:
        raise ValueError("weights sum to zero: no sample to measure the error on")
    return float(np.sqrt(np.sum(w * r * r) / total))


def cbrt_rms(data, model, cos_i=None, weights=None):
    """Weighted RMS of the cube-root residual ``cbrt(data) - cbrt(model)`` (sr^-1/3)."""
    return _weighted_rms(np.cbrt(data) - np.cbrt(model), weights)


def cosine_l2(data, model, cos_i, weights=None):
    """Cosine-weighted L2 of Ngan et al. 2005: weighted RMS of ``(data - model) cos_i``."""
    return _weighted_rms((np.asarray(data) - np.asarray(model)) * np.asarray(cos_i), weights)


def log_rms(data, model, cos_i, weights=None):
    """Log metric of Löw et al. 2012: weighted RMS of ``ln(1+data cos_i) - ln(1+model cos_i)``."""
    c = np.asarray(cos_i)
    return _weighted_rms(np.log1p(np.asarray(data) * c) - np.log1p(np.asarray(model) * c), weights)


def bic(loglike, n_params, n_samples):
    """Bayesian information criterion ``k ln(n) - 2 loglike`` (lower is better)."""
    if n_samples <= 0:
        raise ValueError("BIC needs at least one sample")
    return float(n_params * np.log(n_samples) - 2.0 * loglike)


METRICS = {"cbrt_rms": cbrt_rms, "cosine_l2": cosine_l2, "log_rms": log_rms}


def all_metrics(data, model, cos_i, weights=None):
    """Every metric of :data:`METRICS` as a dict ``{name: value}``."""
    return {name: f(data, model, cos_i, weights) for name, f in METRICS.items()}
