"""Minimax fit of the G1 approximation to one curve: multi-start design, L2 screening and
the SLSQP polish with constraint exchange.

Objective
---------
Minimax absolute error: minimise ``max_theta |G1_approx(theta) - G1(theta)|`` over the
dense grid :func:`~.curve.theta_grid` on ``[0, pi/2]`` (the goal is to beat the published
approximation's maximum error). Local minimax fits are SLSQP on the epigraph form
``min t  s.t.  -t <= r_i <= t``, with the constraints restricted to the neighbourhoods
of the local extrema of ``|r|`` and exchanged until the maximum over the whole grid is
attained on the active set (a Remez-style exchange). They start from L2 fits. Both the
maximum and the RMS error are reported; the RMS is the continuous one,
``sqrt(int_0^{pi/2} r**2 dtheta / (pi/2))`` by the trapezoid rule on the grid. A minimax
fit trades some RMS for a lower maximum.

Multi-start design
------------------
Deterministic: a 9 x 7 grid of ``(ln lambda, ln k)`` (``lambda`` from 8e-7 to 1.6e5,
``k`` from 2 to 800), each completed by the ``b`` that puts the curve's half-value point
``G1 = 1/2`` where the target has it. All 63 starts get a batched, bound-projected
Levenberg-Marquardt L2 fit on about 128 grid points; the ``n_polish`` (3) best results by
max error on the full grid, at least 0.5 apart in ``z``, are polished to minimax and the
best is returned. The landscape has several basins (small ``k`` with ``theta0`` near
``pi/2``, and large ``k`` with small ``lambda``), so one local fit is not enough. A warm
start (:func:`~.posterior.propagate`) skips the design and polishes the given fit directly.
"""

from __future__ import annotations

import numpy as np
from scipy import optimize

from sgdstat.g1fit.curve import (
    _EXACT,
    _HALF_PI,
    _HI,
    _LN10,
    _LO,
    LOG10_C_MAX,
    G1Fit,
    _check_curve,
    _default_theta,
    _feasible,
    _log_c,
    _result,
    _shape,
    _z_from_params,
)
from sgdstat.g1fit.exact import _check_sgd, _exact_g1

__all__ = ["fit_g1_curve", "fit_g1"]

_DESIGN_LN_LAMBDA = np.linspace(-14.0, 12.0, 9)
_DESIGN_LN_K = np.log([2.0, 5.0, 12.0, 30.0, 80.0, 250.0, 800.0])
#: Steps of the batched L2 fit of the design.
_L2_ITERATIONS = 20
#: About this many grid points (every few of the grid) enter the batched L2 fit.
_L2_POINTS = 128
#: Minimal distance in z between two L2 results polished to minimax.
_MIN_START_DISTANCE = 0.5
#: Exchange rounds of the minimax polish; each adds the new extrema to the active set.
_MAX_ROUNDS = 8
#: Extrema of |r| above this fraction of the maximum enter the active set.
_PEAK_FRACTION = 0.3
#: Grid neighbours on each side of an extremum that enter the active set with it.
_PEAK_HALO = 3


def _design(w, y):
    """The screening design: ``(ln lambda, ln k)`` grid completed by the half-value ``b``."""
    order = np.argsort(w)
    w_half = np.interp(0.5, y[order], w[order])
    if not w_half > 0:
        raise ValueError("the target does not pass G1 = 1/2 inside (0, pi/2)")
    ln_lam, ln_k = np.meshgrid(_DESIGN_LN_LAMBDA, _DESIGN_LN_K, indexing="ij")
    lam, k = np.exp(ln_lam), np.exp(ln_k)
    # G1_approx = 1/2 at t_half = ln(1 + 1/(2 lam)) / ln(1 + 1/lam); t = (1 - w b/k)**k.
    ln_t_half = np.log(np.log1p(0.5 / lam) / np.log1p(1.0 / lam))
    b = -k * np.expm1(ln_t_half / k) / w_half
    z = np.stack([ln_lam.ravel(), np.log(b).ravel(), ln_k.ravel()], axis=-1)
    return np.clip(z, _LO, _HI)


def _l2_batch(w, y, z):
    """Batched, bound-projected Levenberg-Marquardt L2 fits from the starts ``z``.

    Parameters
    ----------
    w : ndarray, shape (n,)
        Distance to grazing ``pi/2 - theta``.
    y : ndarray, shape (n,) or (m, n)
        Target: one for every start, or one per start.
    z : ndarray, shape (m, 3)
        Starts in ``(ln lambda, ln b, ln k)``.

    Returns
    -------
    ndarray, shape (m, 3)
        The iterates after ``_L2_ITERATIONS`` steps (each start keeps its own damping).
    """
    z = np.clip(z, _LO, _HI)
    mu = np.full(len(z), 1e-3)
    g, jac = _shape(w[None, :], z.T[:, :, None])
    r = g - y
    cost = np.einsum("mn,mn->m", r, r)
    eye = np.eye(3)
    for _ in range(_L2_ITERATIONS):
        a = np.einsum("mni,mnj->mij", jac, jac)
        grad = np.einsum("mni,mn->mi", jac, r)
        diag = np.einsum("mii->mi", a) + 1e-30
        step = np.linalg.solve(a + mu[:, None, None] * diag[:, :, None] * eye, -grad[..., None])
        z_new = np.clip(z + step[..., 0], _LO, _HI)
        g_new, jac_new = _shape(w[None, :], z_new.T[:, :, None])
        r_new = g_new - y
        cost_new = np.einsum("mn,mn->m", r_new, r_new)
        ok = cost_new < cost
        z[ok], r[ok], jac[ok], cost[ok] = z_new[ok], r_new[ok], jac_new[ok], cost_new[ok]
        mu = np.where(ok, mu / 3.0, mu * 4.0)
    return z


def _select(z, w, y, n_polish):
    """The ``n_polish`` best rows of ``z`` by max error, at least ``_MIN_START_DISTANCE``
    apart."""
    err = np.abs(_shape(w[None, :], z.T[:, :, None], jac=False) - y).max(axis=1)
    chosen = []
    for i in np.argsort(err):
        if all(np.linalg.norm(z[i] - z[j]) >= _MIN_START_DISTANCE for j in chosen):
            chosen.append(i)
        if len(chosen) == n_polish:
            break
    return z[chosen]


def _peaks(r):
    """Indices of the local maxima of ``|r|`` above ``_PEAK_FRACTION`` of the maximum,
    with ``_PEAK_HALO`` neighbours on each side."""
    a = np.abs(r)
    pad = np.concatenate([[-1.0], a, [-1.0]])
    is_peak = (a >= pad[:-2]) & (a >= pad[2:]) & (a >= _PEAK_FRACTION * a.max())
    idx = np.flatnonzero(is_peak)
    sel = (idx[:, None] + np.arange(-_PEAK_HALO, _PEAK_HALO + 1)).ravel()
    return np.unique(np.clip(sel, 0, a.size - 1))



def _minimax(w, y, z0):
    """Minimax polish of ``z0`` by SLSQP with constraint exchange.

    Returns ``(z, max_abs_residual, status)`` for the best iterate by max error among
    those that satisfy the bounds and the ``|log10 c|`` constraint (``z0`` clipped to
    the bounds when none does).
    """
    log_c_max = LOG10_C_MAX * _LN10
    z = np.clip(z0, _LO, _HI)
    r = _shape(w, z, jac=False) - y
    scale = np.abs(r).max()
    if scale <= _EXACT:
        return z, float(scale), "converged"
    best = (z, scale) if _feasible(z) else None
    active = _peaks(r)
    bounds = list(zip(_LO, _HI, strict=True)) + [(0.0, None)]
    status = "exchange: round limit reached"
    for _ in range(_MAX_ROUNDS):
        wa, ya = w[active], y[active]
        ones = np.ones((wa.size, 1))

        def fun(v, wa=wa, ya=ya):
            ra = (_shape(wa, v[:3], jac=False) - ya) / scale
            lc = _log_c(v[:3])[0]
            return np.concatenate([v[3] - ra, v[3] + ra, [log_c_max - lc, log_c_max + lc]])

        def jac(v, wa=wa, ya=ya, ones=ones):
            ja = _shape(wa, v[:3])[1] / scale
            glc = np.append(_log_c(v[:3])[1], 0.0)
            return np.vstack([np.hstack([-ja, ones]), np.hstack([ja, ones]), -glc, glc])

        t0 = np.abs(_shape(wa, z, jac=False) - ya).max() / scale
        res = optimize.minimize(
            lambda v: v[3],
            np.append(z, t0),
            jac=lambda v: np.array([0.0, 0.0, 0.0, 1.0]),
            bounds=bounds,
            constraints=[{"type": "ineq", "fun": fun, "jac": jac}],
            method="SLSQP",
            options={"maxiter": 200, "ftol": 1e-12},
        )
        z = np.clip(res.x[:3], _LO, _HI)
        r = _shape(w, z, jac=False) - y
        err = np.abs(r).max()
        if _feasible(z) and (best is None or err < best[1]):
            best = (z, err)
        if not res.success:
            status = "converged" if best is not None and best[1] <= _EXACT else (
                f"slsqp: {res.message}")
            break
        if err <= res.x[3] * scale * (1 + 1e-6):
            status = "converged"
            break
        active = np.union1d(active, _peaks(r))
    if best is None:
        return np.clip(z0, _LO, _HI), float("nan"), "infeasible: |log10 c| above LOG10_C_MAX"
    return best[0], float(best[1]), status



def fit_g1_curve(theta, target, *, n_polish: int = 3, start: G1Fit | None = None) -> G1Fit:
    """Minimax fit of the G1 approximation to a given curve.

    Parameters
    ----------
    theta : array_like, shape (n,)
        Strictly increasing angles in ``[0, pi/2]``, radians (e.g. :func:`~.curve.theta_grid`).
    target : array_like, shape (n,)
        The curve to approximate, e.g. the exact ``G1(theta)``; it must pass ``1/2``
        inside ``(0, pi/2)`` unless ``start`` is given.
    n_polish : int
        Number of design L2 fits polished to minimax (module docstring).
    start : G1Fit, optional
        Warm start (e.g. the fit of a nearby ``(alpha, p)``): a single minimax polish
        from it, no design.

    Returns
    -------
    G1Fit
        The best polished result by max error on ``theta``; ``n_starts`` is the number
        of starts fitted (the design size, or 1 with ``start``).

    Raises
    ------
    ValueError
        If the arrays are malformed or ``n_polish < 1``.
    """
    theta, y = _check_curve(theta, target)
    w = _HALF_PI - theta
    if start is not None:
        polished, n_fitted = [_minimax(w, y, _z_from_params(start.lam, start.k, start.theta0))], 1
    elif n_polish < 1:
        raise ValueError("n_polish must be >= 1")
    else:
        polished, n_fitted = _multistart(w, y, n_polish)
    z, _, status = _best(polished)
    return _result(theta, y, z, n_fitted, status)


def _multistart(w, y, n_polish):
    """The design, its batched L2 fits and the minimax polish of the ``n_polish`` best:
    the polished ``(z, max_err, status)`` and the design size."""
    design = _design(w, y)
    stride = max(1, w.size // _L2_POINTS)
    starts = _select(_l2_batch(w[::stride], y[::stride], design), w, y, n_polish)
    return [_minimax(w, y, z0) for z0 in starts], len(design)


def _best(polished):
    """The ``(z, max_err, status)`` of least error (NaN errors lose)."""
    best = None
    for result in polished:
        if best is None or result[1] < best[1] or np.isnan(best[1]):
            best = result
    return best



def fit_g1(alpha: float, p: float, *, theta=None, n_polish: int = 3,
           start: G1Fit | None = None) -> G1Fit:
    """Fit the G1 approximation to the exact SGD ``G1(theta; alpha, p)``.

    Parameters
    ----------
    alpha, p : float
        SGD parameters (``alpha > 0``, ``p >= 0``).
    theta : array_like, optional
        Fit and evaluation grid, radians; default :func:`~.curve.theta_grid`.
    n_polish, start
        As in :func:`fit_g1_curve`.

    Returns
    -------
    G1Fit

    Raises
    ------
    ValueError
        If ``alpha`` or ``p`` is out of range or not finite.
    """
    _check_sgd(alpha, p)
    theta = _default_theta() if theta is None else np.asarray(theta, dtype=float)
    return fit_g1_curve(theta, _exact_g1(theta, alpha, p), n_polish=n_polish, start=start)
