"""The G1 approximation over posterior draws of ``(alpha, p)``."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from sgdstat.g1fit.curve import _HALF_PI, _LN10, G1Fit, _default_theta, _result
from sgdstat.g1fit.exact import _check_sgd, _exact_g1, exact_g1_draws
from sgdstat.g1fit.minimax import _multistart
from sgdstat.g1fit.remez import fit_g1_curves

__all__ = ["G1Propagation", "propagate"]


@dataclass(frozen=True)
class G1Propagation:
    """Fits of the G1 approximation over posterior draws of ``(alpha, p)``.

    Attributes
    ----------
    draws : pandas.DataFrame
        One row per draw: ``alpha, p, lambda, c, log10_c, k, theta0, max_err, rms_err,
        status``.
    summary : pandas.DataFrame
        Index ``lambda, c, log10_c, k, theta0, max_err, rms_err``; columns ``median, lower,
        upper`` (the equal-tailed interval of the requested level, 2.5% and 97.5% by
        default).
    reference : G1Fit
        The multi-start fit at the posterior median of ``(alpha, p)``.
    theta : ndarray, shape (m,)
        Angles of the band, radians.
    band_lower, band_median, band_upper : ndarray, shape (m,)
        Pointwise quantiles over the draws of the fitted approximation ``G1(theta)``.
    level : float
        Probability of the intervals and of the band.
    """

    draws: pd.DataFrame
    summary: pd.DataFrame
    reference: G1Fit
    theta: np.ndarray
    band_lower: np.ndarray
    band_median: np.ndarray
    band_upper: np.ndarray
    level: float



def propagate(alpha_draws, p_draws, *, theta=None, band_theta=None, level: float = 0.95,
              n_polish: int = 3) -> G1Propagation:
    """Fit the G1 approximation for each posterior draw of ``(alpha, p)``.

    The polished results of a multi-start fit at the posterior median of ``(alpha, p)``
    (the best is ``reference``) start the batched fits of all draws
    (:func:`~.remez.fit_g1_curves`: L2, then the Remez exchange; draws it does not certify get
    multi-start fits, and every draw is refitted from better fits of its neighbours in
    ``(ln alpha, p)`` scaled by their spreads). The exact curves come from
    :func:`~.exact.exact_g1_draws` (interpolated over the draws' box when that is checked to
    1e-10).

    Parameters
    ----------
    alpha_draws, p_draws : array_like, shape (n,)
        Posterior draws (``alpha > 0``, ``p >= 0``).
    theta : array_like, optional
        Fit grid, radians; default :func:`~.curve.theta_grid`.
    band_theta : array_like, optional
        Angles of the pointwise band, radians; default ``theta``.
    level : float
        Probability of the equal-tailed intervals and of the pointwise band.
    n_polish : int
        Minimax polishes of each multi-start fit (see :func:`~.minimax.fit_g1_curve`).

    Returns
    -------
    G1Propagation

    Raises
    ------
    ValueError
        If the draws are not 1-D of equal length >= 2, not finite with ``alpha > 0`` and
        ``p >= 0``, or ``level`` is not in (0, 1).
    """
    from sgdstat.models.g1_approx import g1_approx

    alpha = np.asarray(alpha_draws, dtype=float)
    p = np.asarray(p_draws, dtype=float)
    if alpha.ndim != 1 or alpha.shape != p.shape or alpha.size < 2:
        raise ValueError("alpha_draws and p_draws must be 1-D of the same length (>= 2)")
    if not 0.0 < level < 1.0:
        raise ValueError("level must be in (0, 1)")
    _check_sgd(alpha, p)
    theta = _default_theta() if theta is None else np.asarray(theta, dtype=float)
    band_theta = theta if band_theta is None else np.asarray(band_theta, dtype=float)

    y_median = _exact_g1(theta, float(np.median(alpha)), float(np.median(p)))
    w = _HALF_PI - theta
    polished, n_design = _multistart(w, y_median, n_polish)
    starts = [_result(theta, y_median, z, n_design, status) for z, _, status in polished]
    reference = min(starts, key=lambda f: (np.isnan(f.max_err), f.max_err))
    x = np.stack([np.log(alpha), p], axis=-1)
    spread = x.std(axis=0)
    fits = fit_g1_curves(theta, exact_g1_draws(theta, alpha, p), starts=starts,
                         coords=x / np.where(spread > 0, spread, 1.0), n_polish=n_polish)

    draws = pd.DataFrame([f.to_dict() for f in fits]).drop(columns="n_starts")
    draws.insert(0, "p", p)
    draws.insert(0, "alpha", alpha)
    tail = 0.5 * (1.0 - level)
    names = ["lambda", "c", "log10_c", "k", "theta0", "max_err", "rms_err"]
    quant = draws[names].quantile([0.5, tail, 1.0 - tail]).T
    quant.columns = ["median", "lower", "upper"]
    curves = g1_approx(
        band_theta[None, :],
        draws["lambda"].to_numpy()[:, None],
        k=draws["k"].to_numpy()[:, None],
        log_c=draws["log10_c"].to_numpy()[:, None] * _LN10,
    )
    lower, median, upper = np.quantile(curves, [tail, 0.5, 1.0 - tail], axis=0)
    return G1Propagation(
        draws=draws,
        summary=quant,
        reference=reference,
        theta=band_theta,
        band_lower=lower,
        band_median=median,
        band_upper=upper,
        level=level,
    )
