"""Refit of the seed's G1 approximation (lambda, c, k) to the exact SGD masking term.

Bagher, Soler & Holzschuch (EGSR 2012), supplemental material, approximate the exact
Smith masking ``G1(theta; alpha, p)`` of the SGD by (see :mod:`sgdstat.models.g1_approx`)::

    G1 ~ 1                                           theta <= theta0
    G1 ~ 1 + lambda (1 - exp(c (theta - theta0)**k))  theta0 < theta <= pi/2
    theta0 = pi/2 - (ln(1 + 1/lambda) / c)**(1/k)

This package fits ``(lambda, c, k)`` (``theta0`` derived) to the exact curve, minimax in
absolute error over a dense grid of ``[0, pi/2]``, for one ``(alpha, p)``, for every draw
of a posterior, and for every row of the published table. Modules, in pipeline order:

* :mod:`~sgdstat.g1fit.curve` - the approximation in the fit coordinates
  ``z = (ln lambda, ln b, ln k)``, its bounds, the grid :func:`theta_grid` and the result
  :class:`G1Fit`;
* :mod:`~sgdstat.g1fit.exact` - the exact SGD ``G1`` target, interpolated over a
  posterior's draws (:func:`exact_g1_draws`);
* :mod:`~sgdstat.g1fit.minimax` - one curve: multi-start design, L2 screening, SLSQP
  minimax polish (:func:`fit_g1_curve`, :func:`fit_g1`);
* :mod:`~sgdstat.g1fit.remez` - many curves at once by the batched Remez exchange
  (:func:`fit_g1_curves`);
* :mod:`~sgdstat.g1fit.posterior` - the fits over posterior draws and their intervals
  and band (:func:`propagate`, :class:`G1Propagation`);
* :mod:`~sgdstat.g1fit.refit` - the workflow's per-channel record: the fit at the ML
  point and over the draws (:func:`g1_posterior_refit`);
* :mod:`~sgdstat.g1fit.published` - our fits against the published ``(lambda, c, k)``
  (:func:`compare_with_published`).

Angles in radians. The method: ``docs/g1fit.md``; its measured accuracy and speed:
``docs/results.md``, "G1 refit". The names below are imported on first access.
"""

from sgdstat._lazy import lazy_exports

__all__ = [
    "LAMBDA_BOUNDS",
    "K_BOUNDS",
    "B_BOUNDS",
    "LOG10_C_MAX",
    "COMPARISON_COLUMNS",
    "G1_QUANTITIES",
    "G1Fit",
    "G1Propagation",
    "theta_grid",
    "fit_g1_curve",
    "fit_g1",
    "fit_g1_curves",
    "exact_g1_draws",
    "propagate",
    "g1_band_theta",
    "g1_posterior_refit",
    "compare_with_published",
    "comparison_stats",
    "comparison_summary",
]

__getattr__ = lazy_exports(__name__, {
    "LAMBDA_BOUNDS": "curve",
    "K_BOUNDS": "curve",
    "B_BOUNDS": "curve",
    "LOG10_C_MAX": "curve",
    "G1Fit": "curve",
    "theta_grid": "curve",
    "exact_g1_draws": "exact",
    "fit_g1_curve": "minimax",
    "fit_g1": "minimax",
    "fit_g1_curves": "remez",
    "G1Propagation": "posterior",
    "propagate": "posterior",
    "G1_QUANTITIES": "refit",
    "g1_band_theta": "refit",
    "g1_posterior_refit": "refit",
    "COMPARISON_COLUMNS": "published",
    "compare_with_published": "published",
    "comparison_stats": "published",
    "comparison_summary": "published",
})
