"""A model of the misfit a maximum-likelihood fit leaves on the MERL grid.

The residuals ``r(x) = T(y(x)) - T(f(x; theta_hat))`` of a BRDF fit to measured data are
not independent noise: they are dominated by what the model cannot represent, which is
smooth over the ``(theta_h, theta_d, phi_d)`` grid (on the NBRDF stand-ins of real MERL
materials the correlation reaches tens of bins along ``theta_h`` and ``theta_d`` and often
the whole ``phi_d`` axis; measured: ``docs/results.md``, "Posterior"), and larger near
the specular peak than elsewhere. The model is

    r(x) = s(x) u(x),    Cov(u(x), u(x')) = rho(x - x'),
    rho(l) = (1 - eta) prod_a exp(-|l_a| / L_a) + eta [l = 0],

with ``s(x)`` the local root mean square of the residuals over a window of grid cells
(:func:`local_scale`; heteroscedastic: the peak's residuals are much larger than the
diffuse region's) and ``u`` a standardised field with a separable exponential correlation
of lengths ``L_a`` (bins) plus an uncorrelated part ``eta`` (the nugget: measurement
noise). ``eta`` and ``L_a`` are fitted by least squares to the empirical autocorrelation of
``u`` along each axis (:func:`fit_misfit`). The exponential form is the roughest of the
usual stationary families and has the heaviest tail, so where the true correlation is
smoother (Gaussian-like at short lags, as for the NBRDF stand-ins) it errs towards more
long-range correlation, i.e. wider intervals.

:func:`score_variability` turns the model into the long-run covariance of the
log-likelihood score, ``J = sum_{x, x'} w s g(x) rho(x - x') w s g(x')^T``: the
covariance of ``sum_i w_i r_i g_i`` (``g = d T(f) / d y``) if the misfit were a random
field of this law. A stationary exponential kernel is separable, so ``rho * field`` is
three one-dimensional exponential smoothings, each a forward and a backward first-order
recursion (:func:`exponential_smooth`): ``J`` costs ``O(k n)`` for ``k`` parameters and
``n`` grid cells, with every lag included (no truncation window to choose).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "WINDOW_FRACTION",
    "MAX_LAG_FRACTION",
    "MisfitModel",
    "grid_fields",
    "local_scale",
    "axis_autocorrelation",
    "fit_misfit",
    "exponential_smooth",
    "score_variability",
    "simulate_field",
    "calibrate_misfit",
]

WINDOW_FRACTION = (1 / 18, 1 / 18, 1 / 20)
"""Window of :func:`local_scale` per axis, as a fraction of the axis length (5 x 5 x 9
cells on the 90 x 90 x 180 MERL grid; at least 3 cells, always odd). How much the
variability ``J`` of the stand-ins depends on this size: ``docs/results.md``,
"Posterior"."""

MAX_LAG_FRACTION = 0.4
"""Largest lag of the autocorrelation fit, as a fraction of the axis length (at most 40
lags)."""

_MAX_LAGS = 40
_LENGTH_RANGE = (0.05, 10.0)  # L_a in [0.05 bins, 10 axis lengths]


def _grid_shape(indices, shape):
    indices = np.asarray(indices, dtype=np.int64)
    if indices.ndim != 2 or indices.shape[1] != 3:
        raise ValueError(f"indices must be array[n, 3], got shape {indices.shape}")
    if np.any(indices < 0):
        raise ValueError("grid indices must be non-negative")
    shape = tuple(int(s) for s in (shape if shape is not None else indices.max(axis=0) + 1))
    if np.any(indices >= np.asarray(shape)):
        raise ValueError(f"grid indices outside the grid {shape}")
    return indices, shape


def grid_fields(values, indices, shape=None) -> tuple[np.ndarray, np.ndarray]:
    """Place per-sample values on the grid.

    Parameters
    ----------
    values : array[n] or array[n, k]
    indices : array[n, 3] of int
        Grid cell ``(i, j, k)`` of each sample.
    shape : tuple of 3 int, optional
        Grid shape (default ``indices.max(axis=0) + 1``).

    Returns
    -------
    fields : array[shape] or array[k, *shape]
        The values in their cells, 0 in empty cells.
    mask : array[shape]
        1 in occupied cells, 0 elsewhere.

    Raises
    ------
    ValueError
        If two samples share a cell or an index lies outside the grid.
    """
    indices, shape = _grid_shape(indices, shape)
    values = np.asarray(values, dtype=float)
    flat = np.ravel_multi_index(tuple(indices.T), shape)
    mask = np.zeros(int(np.prod(shape)))
    np.add.at(mask, flat, 1.0)
    if mask.max(initial=0.0) > 1:
        raise ValueError("several samples share a grid cell")
    cols = values.reshape(values.shape[0], -1).T
    fields = np.zeros((cols.shape[0], mask.size))
    fields[:, flat] = cols
    fields = fields.reshape(cols.shape[0], *shape)
    return (fields[0] if values.ndim == 1 else fields), mask.reshape(shape)


def _window(shape) -> tuple[int, int, int]:
    return tuple(max(3, 2 * int(round(f * n / 2)) + 1) for f, n in zip(WINDOW_FRACTION, shape,
                                                                        strict=True))


def local_scale(residuals, indices, shape=None, *, window=None) -> np.ndarray:
    """Local root mean square of the residuals around each sample.

    ``s(x)^2`` is the mean of ``r^2`` over the occupied cells of a box of ``window``
    cells centred on ``x`` (normalised convolution, so empty cells and the grid edges do
    not bias it).

    Parameters
    ----------
    residuals : array[n]
    indices : array[n, 3] of int
    shape : tuple of 3 int, optional
    window : tuple of 3 odd int, optional
        Default from :data:`WINDOW_FRACTION`.

    Returns
    -------
    array[n]
        ``s`` at each sample (positive wherever the window holds a nonzero residual; the
        smallest positive value elsewhere).
    """
    from scipy.ndimage import uniform_filter

    indices, shape = _grid_shape(indices, shape)
    r2, mask = grid_fields(np.asarray(residuals, float) ** 2, indices, shape)
    window = tuple(window) if window is not None else _window(shape)
    num = uniform_filter(r2, window, mode="constant")
    den = uniform_filter(mask, window, mode="constant")
    idx = tuple(indices.T)
    s2 = num[idx] / np.maximum(den[idx], 1e-300)
    positive = s2 > 0
    if not positive.any():
        return np.ones(len(s2))
    s2[~positive] = s2[positive].min()
    return np.sqrt(s2)


def axis_autocorrelation(field, mask, axis: int, max_lag: int) -> np.ndarray:
    """Empirical autocorrelation of a masked, centred field along one axis.

    Parameters
    ----------
    field : array[n0, n1, n2]
        Centred values, 0 in empty cells.
    mask : array[n0, n1, n2]
        1 in occupied cells, 0 elsewhere.
    axis : int
    max_lag : int

    Returns
    -------
    array[max_lag + 1]
        ``rho(0) = 1``; ``rho(l)`` is the mean product over the occupied pairs ``l``
        cells apart along ``axis`` divided by the mean square over occupied cells
        (``nan`` where no pair exists).
    """
    var = np.sum(field**2) / np.sum(mask)
    rho = np.full(max_lag + 1, np.nan)
    rho[0] = 1.0
    # contiguous along the lag axis, so each shifted pair of slabs is one BLAS dot
    f = np.ascontiguousarray(np.moveaxis(field, axis, 0))
    m = np.ascontiguousarray(np.moveaxis(mask, axis, 0))
    n = f.shape[0]
    for lag in range(1, min(max_lag, n - 1) + 1):
        pairs = np.dot(m[: n - lag].ravel(), m[lag:].ravel())
        if pairs > 0:
            rho[lag] = np.dot(f[: n - lag].ravel(), f[lag:].ravel()) / pairs / var
    return rho


@dataclass(frozen=True)
class MisfitModel:
    """Fitted law of the standardised residual field (module docstring).

    Attributes
    ----------
    window : tuple of 3 int
        Cells of the local-scale box.
    nugget : float
        ``eta``, the uncorrelated share of the standardised variance, in [0, 1].
    lengths : ndarray, shape (3,)
        Correlation lengths ``L_a`` in bins along ``(theta_h, theta_d, phi_d)``.
    empirical : tuple of 3 ndarray
        Empirical autocorrelation of ``u`` per axis at lags ``1..len`` (what was fitted;
        ``nan`` where no pair exists).
    """

    window: tuple
    nugget: float
    lengths: np.ndarray
    empirical: tuple

    def correlation(self, axis: int, lags) -> np.ndarray:
        """Fitted correlation along one axis at integer lags ``>= 1``."""
        lags = np.asarray(lags, dtype=float)
        return (1.0 - self.nugget) * np.exp(-lags / self.lengths[axis])

    def as_dict(self) -> dict:
        """JSON-friendly summary, with the empirical and fitted curves."""
        return {
            "window": [int(w) for w in self.window],
            "nugget": float(self.nugget),
            "lengths": [float(v) for v in self.lengths],
            "autocorrelation": [
                {"empirical": [None if not np.isfinite(v) else float(v) for v in emp],
                 "fitted": [float(v) for v in self.correlation(a, np.arange(1, emp.size + 1))]}
                for a, emp in enumerate(self.empirical)
            ],
        }


def fit_misfit(residuals, indices, shape=None, *, window=None, scale=None) -> MisfitModel:
    """Fit the misfit model to maximum-likelihood residuals.

    Parameters
    ----------
    residuals : array[n]
        Residuals of every sample of the channel (native grid).
    indices : array[n, 3] of int
        Their grid cells.
    shape : tuple of 3 int, optional
    window : tuple of 3 odd int, optional
        Local-scale box (default from :data:`WINDOW_FRACTION`).
    scale : array[n], optional
        Local scale already computed with the same window (:func:`local_scale`).

    Returns
    -------
    MisfitModel
        ``nugget`` and ``lengths`` minimise the squared differences between the fitted
        and the empirical autocorrelations over lags ``1..m_a`` of every axis
        (``m_a = min(40, MAX_LAG_FRACTION * n_a)``).
    """
    from scipy.optimize import least_squares

    indices, shape = _grid_shape(indices, shape)
    window = tuple(window) if window is not None else _window(shape)
    r = np.asarray(residuals, dtype=float)
    s = local_scale(r, indices, shape, window=window) if scale is None else scale
    u = r / s
    field, mask = grid_fields(u - u.mean(), indices, shape)
    empirical = tuple(
        axis_autocorrelation(field, mask, a, max(1, min(_MAX_LAGS, int(MAX_LAG_FRACTION * n))))
        [1:] for a, n in enumerate(shape))
    lags = [np.arange(1, e.size + 1, dtype=float) for e in empirical]
    ok = [np.isfinite(e) for e in empirical]
    lo = np.log(_LENGTH_RANGE[0])
    hi = [np.log(_LENGTH_RANGE[1] * n) for n in shape]

    def misfit(p):
        keep = 1.0 - p[0]
        return np.concatenate([(e - keep * np.exp(-g / np.exp(q)))[m]
                               for e, g, q, m in zip(empirical, lags, p[1:], ok, strict=True)])

    # start: nugget from the lag-1 drop, lengths from the lag-1 correlation of each axis
    r1 = np.array([e[0] if e.size and np.isfinite(e[0]) else 0.0 for e in empirical])
    eta0 = float(np.clip(1.0 - r1.max(), 0.0, 0.9))
    q0 = [float(np.clip(-1.0 / np.log(np.clip(c / (1 - eta0), 1e-3, 1 - 1e-6)), np.exp(lo),
                        np.exp(h) / 2)) for c, h in zip(r1, hi, strict=True)]
    sol = least_squares(misfit, np.r_[eta0, np.log(q0)],
                        bounds=(np.r_[0.0, lo, lo, lo], np.r_[1.0, hi]))
    return MisfitModel(window=window, nugget=float(sol.x[0]), lengths=np.exp(sol.x[1:]),
                       empirical=empirical)


def exponential_smooth(field, length: float, axis: int) -> np.ndarray:
    """``sum_j exp(-|i - j| / length) field[..., j, ...]`` along ``axis`` (no wrap-around).

    A forward and a backward first-order recursion over the axis, each step one
    vectorised operation on a slab of the field (in place on a strided view; along the
    last axis, whose slabs are not contiguous, on a transposed copy).
    """
    a = np.exp(-1.0 / float(length))
    field = np.asarray(field, dtype=float)
    last = axis in (-1, field.ndim - 1)
    x = np.ascontiguousarray(np.moveaxis(field, axis, 0)) if last else np.moveaxis(field, axis, 0)
    out = np.array(x)
    for i in range(1, out.shape[0]):
        out[i] += a * out[i - 1]
    acc = np.zeros_like(out[0])
    for i in range(out.shape[0] - 1, -1, -1):
        out[i] += a * acc
        acc = x[i] + a * acc
    return np.moveaxis(out, 0, axis)


def score_variability(model: MisfitModel, gradients, scale, weights, indices,
                      shape=None) -> np.ndarray:
    """Long-run covariance of the weighted residual scores under the misfit model.

    Parameters
    ----------
    model : MisfitModel
    gradients : array[n, k]
        ``g_i = d T(f_i) / d y`` of the ``k`` parameters at the fit.
    scale : array[n]
        Local residual scale ``s_i``.
    weights : array[n]
        Likelihood weights ``w_i``.
    indices : array[n, 3] of int
    shape : tuple of 3 int, optional

    Returns
    -------
    array[k, k]
        ``J = sum_{i, j} a_i rho(x_i - x_j) a_j^T`` with ``a_i = w_i s_i g_i``: the
        covariance of ``sum_i w_i r_i g_i`` for ``r = s u``.
    """
    indices, shape = _grid_shape(indices, shape)
    a = np.asarray(weights, float)[:, None] * np.asarray(scale, float)[:, None] \
        * np.asarray(gradients, dtype=float)
    fields, mask = grid_fields(a, indices, shape)
    smooth = fields
    for axis, length in enumerate(model.lengths):
        smooth = exponential_smooth(smooth, length, axis + 1)
    smooth = smooth * mask
    k = a.shape[1]
    flat, sflat = fields.reshape(k, -1), smooth.reshape(k, -1)
    j = (1.0 - model.nugget) * (flat @ sflat.T) + model.nugget * (a.T @ a)
    return 0.5 * (j + j.T)


def simulate_field(shape, lengths, rng, *, nugget: float = 0.0) -> np.ndarray:
    """A standardised Gaussian field with the misfit model's correlation.

    ``rho(l) = (1 - nugget) prod_a exp(-|l_a| / L_a) + nugget [l = 0]``: white noise
    filtered by a first-order autoregression along each axis (coefficient
    ``phi = exp(-1 / L_a)``, innovation ``sqrt(1 - phi^2)``, started at a unit-variance
    value, so stationary from the first cell), which makes a separable field with exactly
    these per-axis correlations, plus independent noise for the nugget.

    Parameters
    ----------
    shape : tuple of 3 int
    lengths : sequence of 3 float
        ``L_a`` in cells (``inf`` or very large: constant along that axis).
    rng : numpy.random.Generator
    nugget : float

    Returns
    -------
    array[shape]
        Unit variance at every cell.
    """
    x = rng.standard_normal(tuple(int(v) for v in shape))
    for axis, length in enumerate(lengths):
        phi = float(np.exp(-1.0 / length)) if np.isfinite(length) else 1.0
        gain = np.sqrt(max(1.0 - phi**2, 0.0))
        y = np.moveaxis(x, axis, 0)  # a view: the recursion runs over slabs in place
        for i in range(1, y.shape[0]):
            y[i] = phi * y[i - 1] + gain * y[i]
    return np.sqrt(1.0 - nugget) * x + np.sqrt(nugget) * rng.standard_normal(x.shape)


def calibrate_misfit(model: MisfitModel, scale, absorb, weights, indices, shape, rng, *,
                     nsim: int = 2, iterations: int = 1) -> tuple[MisfitModel, np.ndarray]:
    """Correct the misfit fit for what the model fit absorbs (simulation, one step).

    The residuals of a fit are the misfit field minus its projection on the fit's tangent
    space, and their empirical correlation is biased low by the finite grid and the
    removed mean, so :func:`fit_misfit` underestimates lengths and amplitude (on
    regressions of five smooth terms over 24 x 24 x 48 and 30 x 30 x 60 grids, the
    sandwich variance by 25-55%); the fit absorbs most where its gradients are large (the
    specular peak), so the residuals there understate the misfit most. Fields of the
    fitted law are simulated (:func:`simulate_field`, times ``scale``), the fit's linear
    response removed (``absorb``), and the misfit model refitted to them; the parameters
    are moved by the difference (``p <- p + (p_hat - mean p_sim)`` for the nugget and the
    log-lengths, the indirect-inference step of Gourieroux, Monfort & Renault 1993) and
    the scale, sample by sample, by the ratio of the simulated fields' local mean square
    to their residuals' (:func:`local_scale` of both, averaged over the simulations)
    (``tests/unit/test_posterior_misfit.py`` checks the result against Monte Carlo).

    Parameters
    ----------
    model : MisfitModel
        :func:`fit_misfit` of the residuals.
    scale : array[n]
        Their local scale.
    absorb : callable
        ``absorb(field array[n]) -> array[n]``: the part of a residual field the fit
        would absorb (its projection on the tangent space in the likelihood's metric).
    weights : array[n]
        Likelihood weights (unused by the local ratios; kept for the projection's
        caller-side metric).
    indices : array[n, 3] of int
    shape : tuple of 3 int
    rng : numpy.random.Generator
    nsim : int
        Simulated fields per iteration.
    iterations : int
        Fixed-point iterations (each simulates the same fields, with the corrected
        parameters of the previous one).

    Returns
    -------
    model : MisfitModel
        Corrected nugget and lengths (same window and empirical curves).
    amplitude : array[n]
        Factor on ``scale`` per sample (``>= 1``).
    """
    indices, shape = _grid_shape(indices, shape)
    cells = tuple(indices.T)
    p_hat = np.r_[model.nugget, np.log(model.lengths)]
    p = p_hat.copy()
    lo, hi = np.log(_LENGTH_RANGE[0]), [np.log(_LENGTH_RANGE[1] * n) for n in shape]
    state = rng.bit_generator.state  # the same fields in every iteration (common numbers)
    for _ in range(int(iterations)):
        rng.bit_generator.state = state
        lengths = np.exp(p[1:])
        nugget = float(p[0])
        sims = []
        field_ms = np.zeros(len(scale))
        resid_ms = np.zeros(len(scale))
        for _ in range(int(nsim)):
            u = simulate_field(shape, lengths, rng, nugget=nugget)[cells]
            field = scale * u
            resid = field - absorb(field)
            field_ms += local_scale(field, indices, shape, window=model.window) ** 2
            resid_scale = local_scale(resid, indices, shape, window=model.window)
            resid_ms += resid_scale**2
            refit = fit_misfit(resid, indices, shape, window=model.window, scale=resid_scale)
            sims.append(np.r_[refit.nugget, np.log(refit.lengths)])
        p = p + (p_hat - np.mean(sims, axis=0))
        p = np.r_[np.clip(p[0], 0.0, 1.0), np.clip(p[1:], lo, hi)]
    corrected = MisfitModel(window=model.window, nugget=float(p[0]), lengths=np.exp(p[1:]),
                            empirical=model.empirical)
    return corrected, np.sqrt(np.maximum(field_ms / np.maximum(resid_ms, 1e-300), 1.0))
