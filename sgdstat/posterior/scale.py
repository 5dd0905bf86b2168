"""Honest likelihood scale for ~1e6 spatially correlated samples: the power posterior.

With an iid likelihood over ~1e6 MERL samples the posterior width is ``O(n**-1/2)`` and
intervals are decided by model misfit, whose residuals are smooth over the measurement
grid. Following the coarsened / power posterior of Miller & Dunson (2019, JASA 114,
"Robust Bayesian inference via coarsening", section 3: the power posterior
``prior * L**zeta``), the log-likelihood is multiplied by

    temper = n_eff / n,

the fraction of effectively independent samples. ``n_eff`` comes from the
autocorrelation of the maximum-likelihood residuals on the (theta_h, theta_d, phi_d)
grid. Per axis ``a`` the empirical lag-``l`` autocorrelation ``rho_a(l)`` (pairs of
occupied cells ``l`` apart along ``a``, no wrap-around) gives the window ``W_a``: the
number of lags before ``rho_a`` first drops to zero or below (Geyer's initial positive
sequence, truncated at ``max_lag``) and the reported correlation length
``tau_a = 1 + 2 sum_{l=1}^{W_a} rho_a(l)``. Then

    n_eff = n / max(1, kappa),   kappa = sum_{|l_a| <= W_a} rho(l),

the sum of the empirical 3-D autocorrelation over the box of lags (every direction,
by FFT; :func:`integrated_autocorrelation`). For a stationary field the variance of a
sample mean is ``sigma**2 / n * kappa``, so ``n_eff`` is the number of iid samples with
the same information about a location parameter. For a separable field ``kappa`` is
``prod_a tau_a``; for iid noise plus a correlated field (the usual case: measurement
noise and a smooth misfit) the product underestimates it, because the iid part dilutes
each axis's correlation separately. The estimate should use residuals at the
native grid resolution (every sample of the channel, not a subsample). Methods:
``"none"`` (temper 1), ``"power"`` (above) and ``"sandwich"``: the same power posterior
with ``temper = 1 / lambda_max``, ``lambda_max`` the largest generalised eigenvalue of
``(J, H)``, where ``H = sum_x s(x) s(x)^T`` and ``J = sum_{|l_a| <= b_a} sum_x s(x)
s(x + l)^T`` are the short- and long-run (HAC, truncated kernel) covariances of the
per-sample scores ``s_i = w_i r_i d r_i / d z`` of the model parameters on the grid, with
window ``b_a = min(n_a - 1, ceil(2 (tau_a - 1)))`` (four one-sided correlation lengths
``sum_l rho_a(l)``). ``H^-1 J`` is the variance inflation of the maximum-likelihood
estimate in each direction (sandwich covariance ``H^-1 J H^-1`` against ``H^-1``), so the
tempered posterior is at least as wide as the sandwich in every direction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "METHODS",
    "residual_jacobian",
    "long_run_inflation",
    "ScaleCorrection",
    "axis_autocorrelation",
    "correlation_lengths",
    "integrated_autocorrelation",
    "scale_correction",
]

METHODS = ("none", "power", "sandwich")


def _field(residuals, indices, shape):
    residuals = np.asarray(residuals, dtype=float).reshape(-1)
    indices = np.asarray(indices, dtype=np.int64)
    if indices.shape != (residuals.size, 3):
        raise ValueError(f"indices must be array[n, 3], got {indices.shape} for n={residuals.size}")
    if np.any(indices < 0):
        raise ValueError("grid indices must be non-negative")
    shape = tuple(int(s) for s in (shape if shape is not None else indices.max(axis=0) + 1))
    ok = np.isfinite(residuals)
    cell = np.ravel_multi_index(tuple(indices[ok].T), shape)
    count = np.bincount(cell, minlength=int(np.prod(shape)))
    if count.max(initial=0) > 1:
        raise ValueError("several residuals share a grid cell")
    field = np.zeros(shape)
    centred = residuals[ok]
    field.flat[cell] = centred - centred.mean()
    return field, count.reshape(shape).astype(float)


def axis_autocorrelation(field, mask, axis: int, max_lag: int, *,
                         until_nonpositive: bool = False) -> np.ndarray:
    """Empirical autocorrelation of a masked field along one axis.

    Parameters
    ----------
    field : array[n0, n1, n2]
        Centred residuals, 0 in empty cells.
    mask : array[n0, n1, n2]
        1 in occupied cells, 0 elsewhere.
    axis : int
    max_lag : int
    until_nonpositive : bool, optional
        Stop after the first lag whose ``rho`` is not positive (the later entries stay
        ``nan``); what the integrated correlation length uses.

    Returns
    -------
    array[max_lag + 1]
        ``rho(0) = 1``; ``rho(l)`` is the mean product over occupied pairs ``l`` apart
        divided by the mean square over occupied cells (``nan`` where no pair exists).
    """
    var = np.sum(field**2) / np.sum(mask)
    rho = np.full(max_lag + 1, np.nan)
    rho[0] = 1.0
    field, mask = np.moveaxis(field, axis, 0), np.moveaxis(mask, axis, 0)
    n = field.shape[0]
    for lag in range(1, min(max_lag, n - 1) + 1):
        pairs = np.sum(mask[: n - lag] * mask[lag:])
        if pairs > 0:
            rho[lag] = np.sum(field[: n - lag] * field[lag:]) / pairs / var
        if until_nonpositive and not rho[lag] > 0:
            break
    return rho


def correlation_lengths(
    residuals, indices, *, shape=None, max_lag: int | None = None
) -> np.ndarray:
    """Integrated correlation length of residuals along each grid axis.

    Parameters
    ----------
    residuals : array[n]
        Residuals (e.g. standardised maximum-likelihood residuals) of the samples.
    indices : array[n, 3] of int
        Grid cell ``(i, j, k)`` of each sample (theta_h, theta_d, phi_d bins).
    shape : tuple of 3 int, optional
        Grid shape (default: ``indices.max(axis=0) + 1``).
    max_lag : int, optional
        Largest lag summed (default: half the axis length).

    Returns
    -------
    array[3]
        ``tau_a = 1 + 2 * sum of rho_a(l)`` over the initial positive lags, in grid cells.
    """
    positive = _initial_positive(*_field(residuals, indices, shape), max_lag)
    return np.array([1.0 + 2.0 * float(np.sum(rho)) for rho in positive])


def _initial_positive(field, mask, max_lag) -> list:
    """Per axis, ``rho_a(1), rho_a(2), ...`` up to the last lag before the first ``<= 0``."""
    out = []
    for axis in range(3):
        lag_max = max_lag if max_lag is not None else max(1, field.shape[axis] // 2)
        rho = axis_autocorrelation(field, mask, axis, lag_max, until_nonpositive=True)[1:]
        stop = np.flatnonzero(~(rho > 0))
        out.append(rho[: stop[0]] if stop.size else rho)
    return out


@dataclass(frozen=True)
class ScaleCorrection:
    """Effect of the likelihood-scale correction.

    Attributes
    ----------
    method : str
        ``"none"`` or ``"power"``.
    n : int
        Number of residuals used (samples of the channel at native resolution).
    n_eff : float
        Effective number of independent samples (``n`` for ``"none"``).
    temper : float
        Factor multiplying the log-likelihood, ``n_eff / n``.
    corr_length : array[3] or None
        Per-axis integrated correlation lengths (``None`` for ``"none"``).
    """

    method: str
    n: int
    n_eff: float
    temper: float
    corr_length: np.ndarray | None

    def as_dict(self) -> dict:
        """JSON-friendly dictionary."""
        return {
            "method": self.method,
            "n": int(self.n),
            "n_eff": float(self.n_eff),
            "temper": float(self.temper),
            "corr_length": None
            if self.corr_length is None
            else [float(t) for t in self.corr_length],
        }


def residual_jacobian(likelihood, z, names=None, *, step: float = 1e-6) -> np.ndarray:
    """Derivatives of the residuals with respect to unconstrained coordinates.

    Central differences of ``likelihood.residuals`` (one batched evaluation of
    ``2 k`` parameter points).

    Parameters
    ----------
    likelihood : Likelihood
        Has ``space`` and ``residuals(natural)`` (batched over ``(m, 1)`` columns).
    z : array[d]
        Point in unconstrained coordinates.
    names : sequence of str, optional
        Coordinates to differentiate (default the model parameters,
        ``likelihood.space.model_names``).
    step : float, optional

    Returns
    -------
    array[n, k]
    """
    space = likelihood.space
    names = tuple(names or space.model_names)
    cols = [space.names.index(n) for n in names]
    z = np.asarray(z, dtype=float)
    pts = np.repeat(z[None, :], 2 * len(cols), axis=0)
    for a, c in enumerate(cols):
        pts[2 * a, c] += step
        pts[2 * a + 1, c] -= step
    r = np.asarray(likelihood.residuals(space.to_natural(pts)), dtype=float)
    return ((r[0::2] - r[1::2]) / (2 * step)).T


def _lag_window(pad, bandwidth) -> np.ndarray:
    """0/1 array over circular lags of a padded grid: 1 where ``|lag_a| <= b_a`` per axis."""
    window = np.ones(pad)
    for axis, (m, b) in enumerate(zip(pad, bandwidth, strict=True)):
        lag = np.minimum(np.arange(m), m - np.arange(m))
        window = window * (lag <= b).reshape([-1 if i == axis else 1 for i in range(len(pad))])
    return window


def integrated_autocorrelation(residuals, indices, *, shape, bandwidth) -> float:
    """Sum of the empirical 3-D autocorrelation of residuals over a box of lags.

    ``kappa = sum_{|l_a| <= b_a} rho(l)`` with ``rho(l)`` the mean product of centred
    residuals over the occupied pairs ``l`` apart (any direction, by FFT, no wrap-around)
    divided by their mean square. For a stationary field the variance of a sample mean is
    ``sigma**2 / n * kappa`` (for all lags inside the box), separable or not: e.g. iid
    noise plus a correlated field, whose per-axis correlation lengths multiply to less.

    Parameters
    ----------
    residuals : array[n]
    indices : array[n, 3] of int
    shape : tuple of 3 int
    bandwidth : sequence of 3 int
        Largest lag per axis (0: that axis contributes lag 0 only).

    Returns
    -------
    float
        ``kappa`` (1 for iid residuals up to noise).
    """
    return _integrated_autocorrelation(*_field(residuals, indices, shape), bandwidth)


def _integrated_autocorrelation(field, mask, bandwidth) -> float:
    bandwidth = tuple(int(b) for b in bandwidth)
    pad = tuple(n + b for n, b in zip(field.shape, bandwidth, strict=True))
    f = np.fft.rfftn(field, s=pad, axes=(0, 1, 2))
    m = np.fft.rfftn(mask, s=pad, axes=(0, 1, 2))
    prod = np.fft.irfftn(f * np.conj(f), s=pad, axes=(0, 1, 2))
    pairs = np.rint(np.fft.irfftn(m * np.conj(m), s=pad, axes=(0, 1, 2)))
    var = np.sum(field**2) / np.sum(mask)
    use = (_lag_window(pad, bandwidth) > 0) & (pairs > 0)
    return float(np.sum(prod[use] / pairs[use]) / var)


def long_run_inflation(scores, indices, *, shape, bandwidth) -> np.ndarray:
    """Generalised eigenvalues of the long-run against the short-run score covariance.

    Parameters
    ----------
    scores : array[n, k]
        Per-sample scores.
    indices : array[n, 3] of int
        Grid cells of the samples.
    shape : tuple of 3 int
    bandwidth : sequence of 3 int
        Largest lag summed per axis (truncated kernel; 0 = that axis uncorrelated).

    Returns
    -------
    array[k]
        Ascending eigenvalues ``lambda`` of ``J v = lambda H v`` (1 for iid scores).
    """
    from scipy.linalg import eigh

    scores = np.asarray(scores, dtype=float)
    indices = np.asarray(indices, dtype=np.int64)
    shape = tuple(int(v) for v in shape)
    bandwidth = tuple(int(b) for b in bandwidth)
    k = scores.shape[1]
    fields = np.zeros((k, *shape))
    idx = tuple(indices.T)
    for a in range(k):
        np.add.at(fields[a], idx, scores[:, a])
    pad = tuple(n + b for n, b in zip(shape, bandwidth, strict=True))
    spec = np.fft.rfftn(fields, s=pad, axes=(1, 2, 3))
    window = _lag_window(pad, bandwidth)
    h = scores.T @ scores
    j = np.empty((k, k))
    for a in range(k):
        for b in range(a, k):
            cross = np.fft.irfftn(spec[a] * np.conj(spec[b]), s=pad, axes=(0, 1, 2))
            j[a, b] = j[b, a] = float(np.sum(window * cross))
    h = h + 1e-12 * np.trace(h) * np.eye(k)
    return eigh(0.5 * (j + j.T), h, eigvals_only=True)


def scale_correction(
    method: str,
    residuals,
    indices=None,
    *,
    shape=None,
    max_lag=None,
    jacobian=None,
    weights=None,
) -> ScaleCorrection:
    """Likelihood temper factor for the chosen method.

    Parameters
    ----------
    method : {"none", "power", "sandwich"}
    residuals : array[n]
        Maximum-likelihood residuals of every sample of the channel.
    indices : array[n, 3] of int, optional
        Grid cells of the residuals (required for ``"power"`` and ``"sandwich"``).
    shape, max_lag : optional
        Passed to :func:`correlation_lengths`.
    jacobian : array[n, k], optional
        ``d r_i / d z`` of the model parameters (:func:`residual_jacobian`); required
        for ``"sandwich"``.
    weights : array[n], optional
        Likelihood weights ``w_i`` (default ones).

    Returns
    -------
    ScaleCorrection
    """
    n = int(np.count_nonzero(np.isfinite(np.asarray(residuals, dtype=float))))
    if method == "none":
        return ScaleCorrection("none", n, float(n), 1.0, None)
    if method not in METHODS:
        raise ValueError(f"unknown scale method {method!r}; expected one of {METHODS}")
    if indices is None:
        raise ValueError("the power posterior needs the grid indices of the residuals")
    field, mask = _field(residuals, indices, shape)
    grid = field.shape
    positive = _initial_positive(field, mask, max_lag)
    taus = np.array([1.0 + 2.0 * float(np.sum(rho)) for rho in positive])
    if method == "power":
        band = [min(g - 1, rho.size) for g, rho in zip(grid, positive, strict=True)]
        factor = max(1.0, _integrated_autocorrelation(field, mask, band))
    else:
        if jacobian is None:
            raise ValueError("the sandwich correction needs the residual Jacobian")
        r = np.asarray(residuals, dtype=float).reshape(-1)
        w = np.ones_like(r) if weights is None else np.asarray(weights, dtype=float)
        scores = (w * r)[:, None] * np.asarray(jacobian, dtype=float)
        band = [min(g - 1, int(np.ceil(2 * (t - 1)))) for g, t in zip(grid, taus, strict=True)]
        factor = max(
            1.0, float(np.max(long_run_inflation(scores, indices, shape=grid, bandwidth=band)))
        )
    n_eff = n / factor
    return ScaleCorrection(method, n, n_eff, n_eff / n, taus)
