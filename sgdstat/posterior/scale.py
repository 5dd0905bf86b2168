"""Honest scale for a misspecified model on ~1e6 correlated samples: the sandwich adjustment.

With an iid likelihood over a million MERL samples the posterior of a BRDF model is
``O(n**-1/2)`` wide, while the fit's residuals are dominated by smooth model misfit
(:mod:`sgdstat.posterior.misfit`). If that misfit were a random field of the fitted law,
the maximum-likelihood estimate would vary by the sandwich covariance

    V = H^-1 J H^-1,

with ``H`` the negative Hessian of the log-likelihood at the fit (box coordinates ``y``
of :class:`~sgdstat.fit.transforms.ParameterSpace`, model parameters only) and ``J`` the
long-run covariance of its score under the misfit model
(:func:`~sgdstat.posterior.misfit.score_variability`). ``J v = lambda H v`` gives the
variance inflation ``lambda_i`` (floored at 1: never narrower than the iid posterior)
along each direction; on the NBRDF stand-ins the ``lambda_i`` of one channel span decades
(measured: ``docs/results.md``, "Posterior"), so no single factor makes every parameter
honest.

Methods (:data:`METHODS`):

``"sandwich"`` (default)
    The curvature-adjusted likelihood of Ribatet, Cooley & Davison (2012, Statistica
    Sinica 22; also Chandler & Bate 2007, Biometrika 94):

        l_adj(y) = l(y_hat + C (y - y_hat)),   C = W diag(lambda^-1/2) W^T H,

    with ``W`` the generalised eigenvectors (``W^T H W = I``), so that
    ``C^T H C = H J^-1 H = V^-1``: the posterior ``prior(y) exp(l_adj(y))`` has the
    sandwich covariance around the fit, in every direction, while its density is still
    the full-data likelihood evaluated at one point (exactly checkable). ``C`` contracts,
    so the likelihood is only evaluated within the iid posterior's reach of ``y_hat``,
    where the control variate of :mod:`sgdstat.posterior.control_variate` is accurate to
    its third-order remainder. The noise parameters are not adjusted.
``"temper"``
    The likelihood to the power ``temper = n_eff / n`` (the coarsened posterior of
    Miller & Dunson 2019): ``l`` times ``temper``; matches the sandwich in volume, not
    per direction.
``"none"``
    The iid posterior.

``n_eff = n / gmean(lambda)`` summarises the inflation (the iid posterior of ``n_eff``
samples has the volume of the sandwich region); per parameter
``n_eff_j = n (H^-1)_jj / V_jj``. Its uncertainty (``n_eff_range``) is the range of
``n_eff`` over misfit models refitted on the two halves of the grid along ``theta_d``
(the same gradients and scale), the axis along which the stand-ins' residual structure
changes most.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sgdstat.posterior.misfit import (
    MisfitModel,
    calibrate_misfit,
    fit_misfit,
    local_scale,
    score_variability,
)

__all__ = [
    "METHODS",
    "LinearAdjustment",
    "HonestScale",
    "score_residuals",
    "residuals_and_gradients",
    "honest_scale",
]

METHODS = ("sandwich", "temper", "none")
"""Honest-scale methods (``posterior.scale`` in the config)."""

CALIBRATION_ITERATIONS = 1
"""Fixed-point iterations of :func:`~sgdstat.posterior.misfit.calibrate_misfit`."""

_EIG_FLOOR = 1e-12


def score_residuals(likelihood, residuals, natural) -> np.ndarray:
    """Per-sample ``e_i`` with ``d loglike / d y = sum_i w_i e_i g_i`` (``g = d T(f) / d y``).

    ``r / sigma^2`` for the Gaussian kinds, ``(nu + 1) r / (nu sigma^2 + r^2)`` for
    Student-t, from the residuals ``r`` at ``natural`` (one value per parameter).
    """
    r = np.asarray(residuals, dtype=float).reshape(-1)
    sigma = float(np.asarray(natural["sigma"]).reshape(-1)[0])
    if likelihood.kind == "student_t_cbrt":
        nu = float(np.asarray(natural["nu"]).reshape(-1)[0])
        return (nu + 1.0) * r / (nu * sigma**2 + r**2)
    return r / sigma**2


def residuals_and_gradients(likelihood, y, *, step: float = 1e-6):
    """Residuals at box coordinates ``y`` and ``g = d T(f) / d y`` of the model parameters.

    One batched evaluation of ``k + 1`` points (forward differences, ``step`` in each box
    coordinate: ``g`` enters the sandwich, where an ``O(step)`` error is immaterial).

    Returns
    -------
    residuals : array[n]
    gradients : array[n, k]
    """
    space = likelihood.space
    k = len(space.model_names)
    y = np.asarray(y, dtype=float)
    pts = np.repeat(y[None, :], k + 1, axis=0)
    pts[1:, :k] += step * np.eye(k)
    r = np.asarray(likelihood.residuals(space.box_to_natural(pts)), dtype=float)
    return r[0], -((r[1:] - r[0]) / step).T


@dataclass(frozen=True)
class LinearAdjustment:
    """``centre + matrix (x - centre)``: the adjusted point of the sampler's coordinates ``x``.

    Attributes
    ----------
    centre : ndarray, shape (ndim,)
    matrix : ndarray, shape (ndim, ndim)
    """

    centre: np.ndarray
    matrix: np.ndarray

    def __call__(self, y) -> np.ndarray:
        """The adjusted points of ``y`` (``array[m, ndim]``)."""
        return self.centre + (np.asarray(y, dtype=float) - self.centre) @ self.matrix.T


@dataclass(frozen=True)
class HonestScale:
    """The honest scale of one channel (module docstring).

    Attributes
    ----------
    method : str
        One of :data:`METHODS`.
    n : int
        Samples of the likelihood.
    names : tuple of str
        Adjusted (free model) parameters, in coordinate order.
    y_hat : ndarray, shape (d,)
        Box coordinates of the fit (all parameters).
    inflation : ndarray, shape (k,)
        Variance inflation ``lambda_i`` of the sandwich over the iid posterior, ascending
        (ones for ``"none"``).
    n_eff : float
        ``n / gmean(inflation)``.
    n_eff_params : dict of str to float
        ``n (H^-1)_jj / V_jj`` per model parameter.
    n_eff_range : tuple of float
        Range of ``n_eff`` over the split-half misfit models (``(n_eff, n_eff)`` when
        not computed).
    temper : float
        Power on the likelihood (``n_eff / n`` for ``"temper"``, else 1).
    adjustment : LinearAdjustment, optional
        ``x_hat + C (x - x_hat)`` in the sampler's coordinates, ``C`` extended by the
        identity on the noise parameters (``"sandwich"`` only).
    misfit : MisfitModel, optional
        The fitted misfit law (None for ``"none"``).
    pinned : tuple of str
        Parameters pinned on a bound by the fit (:class:`~sgdstat.posterior.density.Coordinates`);
        the adjustment acts on the others.
    """

    method: str
    n: int
    names: tuple
    y_hat: np.ndarray
    inflation: np.ndarray
    n_eff: float
    n_eff_params: dict = field(default_factory=dict)
    n_eff_range: tuple = (np.nan, np.nan)
    temper: float = 1.0
    adjustment: LinearAdjustment | None = None
    misfit: MisfitModel | None = None
    pinned: tuple = ()

    def as_dict(self) -> dict:
        """JSON-friendly summary (``misfit`` with its autocorrelation curves)."""
        return {
            "method": self.method,
            "n": int(self.n),
            "n_eff": float(self.n_eff),
            "n_eff_range": [float(v) for v in self.n_eff_range],
            "n_eff_params": {k: float(v) for k, v in self.n_eff_params.items()},
            "inflation": [float(v) for v in self.inflation],
            "temper": float(self.temper),
            "pinned": list(self.pinned),
            "misfit": None if self.misfit is None else self.misfit.as_dict(),
        }


def _positive_definite(h) -> np.ndarray:
    w, v = np.linalg.eigh(0.5 * (h + h.T))
    w = np.maximum(np.abs(w), _EIG_FLOOR * max(float(np.max(np.abs(w))), 1e-300))
    return (v * w) @ v.T


def _inflation(hess, var):
    """Generalised eigenvalues ``lambda`` (ascending, floored at 1) and vectors ``W`` of
    ``var w = lambda hess w`` with ``W^T hess W = I``."""
    from scipy.linalg import eigh

    lam, w = eigh(0.5 * (var + var.T), hess)
    return np.maximum(lam, 1.0), w


def _n_eff(n, lam) -> float:
    return float(n / np.exp(np.mean(np.log(lam))))


def honest_scale(method: str, likelihood, coords, indices, shape, *, engine: str = "auto",
                 window=None, split: bool = True, nsim: int = 2, seed: int = 0) -> HonestScale:
    """The honest scale of one channel from its maximum-likelihood fit.

    Parameters
    ----------
    method : {"sandwich", "temper", "none"}
    likelihood : sgdstat.fit.likelihood.Likelihood
        All samples of the channel at native resolution.
    coords : sgdstat.posterior.density.Coordinates
        The sampler's coordinates, built at the fit (``coords.y_hat``) with its active
        constraints: the adjustment acts on the free model parameters.
    indices : array[n, 3] of int
        Grid cells of the likelihood's samples.
    shape : tuple of 3 int
        The grid.
    engine : str
        Derivative engine of the Hessian
        (:func:`~sgdstat.posterior.control_variate.loglike_derivatives`).
    window : tuple of 3 odd int, optional
        Local-scale box of :func:`~sgdstat.posterior.misfit.local_scale`.
    split : bool
        Compute ``n_eff_range`` from the two halves along ``theta_d``.
    nsim : int
        Simulated fields of :func:`~sgdstat.posterior.misfit.calibrate_misfit`.
    seed : int
        Seeds those simulations.

    Returns
    -------
    HonestScale
    """
    from sgdstat.posterior.control_variate import loglike_derivatives

    if method not in METHODS:
        raise ValueError(f"unknown honest-scale method {method!r}; expected one of {METHODS}")
    space = likelihood.space
    k = len(space.model_names)
    y_hat = coords.y_hat
    cols = [c for c, name in enumerate(coords.names) if name in space.model_names]
    names = tuple(coords.names[c] for c in cols)
    n = int(likelihood.n)
    if method == "none":
        return HonestScale(method, n, names, y_hat, np.ones(len(cols)), float(n),
                           {p: float(n) for p in names}, (float(n), float(n)),
                           pinned=tuple(coords.pinned))
    natural = space.box_to_natural(y_hat[None, :])
    residuals, g = residuals_and_gradients(likelihood, y_hat)
    e = score_residuals(likelihood, residuals, natural)
    w = likelihood.weight
    indices = np.asarray(indices, dtype=np.int64)
    _, _, h_full = loglike_derivatives(likelihood, y_hat, engine, coords="box")
    face = coords.basis[:k][:, cols]  # d y_model / d x_free_model
    hess = _positive_definite(face.T @ (-h_full[:k, :k]) @ face)
    s = local_scale(e, indices, shape, window=window)
    fitted_misfit = fit_misfit(e, indices, shape, window=window, scale=s)
    grad = g @ face
    sigma2 = float(np.asarray(natural["sigma"]).reshape(-1)[0]) ** 2

    def absorb(field):  # the fit's linear response to a residual field (score units)
        return grad @ np.linalg.solve(hess, grad.T @ (w * field)) / sigma2

    misfit, amplitude = calibrate_misfit(fitted_misfit, s, absorb, w, indices, shape,
                                         np.random.default_rng(seed), nsim=nsim,
                                         iterations=CALIBRATION_ITERATIONS)
    s = amplitude * s
    shift = np.r_[misfit.nugget - fitted_misfit.nugget,
                  np.log(misfit.lengths / fitted_misfit.lengths)]
    lam, vecs = _inflation(hess, score_variability(misfit, grad, s, w, indices, shape))
    n_eff = _n_eff(n, lam) if lam.size else float(n)
    n_eff_range = (n_eff, n_eff)
    if split and lam.size:
        values = [n_eff]
        mid = int(shape[1]) // 2
        for half in (indices[:, 1] < mid, indices[:, 1] >= mid):
            if half.sum() < 100:
                continue
            sub = fit_misfit(e[half], indices[half], shape, window=misfit.window,
                             scale=s[half] / amplitude[half])
            sub = MisfitModel(sub.window, float(np.clip(sub.nugget + shift[0], 0.0, 1.0)),
                              sub.lengths * np.exp(shift[1:]), sub.empirical)
            values.append(_n_eff(n, _inflation(
                hess, score_variability(sub, grad, s, w, indices, shape))[0]))
        n_eff_range = (float(min(values)), float(max(values)))
    c = (vecs / np.sqrt(lam)) @ vecs.T @ hess
    iid = np.linalg.inv(hess)
    adjusted = np.linalg.inv(c.T @ hess @ c) if method == "sandwich" else iid * n / n_eff
    n_eff_params = {p: float(n * iid[j, j] / adjusted[j, j]) for j, p in enumerate(names)}
    adjustment = None
    temper = 1.0
    if method == "sandwich":
        matrix = np.eye(coords.ndim)
        matrix[np.ix_(cols, cols)] = c
        adjustment = LinearAdjustment(coords.x_hat, matrix)
    else:
        temper = n_eff / n
    return HonestScale(method, n, names, y_hat, lam, n_eff, n_eff_params, n_eff_range,
                       temper, adjustment, misfit, tuple(coords.pinned))
