"""Refit of the seed's G1 approximation (lambda, c, k) to the exact SGD masking term.

Bagher, Soler & Holzschuch (EGSR 2012), supplemental material, approximate the exact
Smith masking ``G1(theta; alpha, p)`` of the SGD by (see :mod:`sgdstat.models.g1_approx`)::

    G1 ~ 1                                           theta <= theta0
    G1 ~ 1 + lambda (1 - exp(c (theta - theta0)**k))  theta0 < theta <= pi/2
    theta0 = pi/2 - (ln(1 + 1/lambda) / c)**(1/k)

This module fits ``(lambda, c, k)`` (``theta0`` derived) for given ``(alpha, p)``.

Objective
---------
Minimax absolute error: minimise ``max_theta |G1_approx(theta) - G1(theta)|`` over the
dense grid :func:`theta_grid` on ``[0, pi/2]`` (the goal is to beat the published
approximation's maximum error). Local minimax fits are SLSQP on the epigraph form
``min t  s.t.  -t <= r_i <= t``, with the constraints restricted to the neighbourhoods
of the local extrema of ``|r|`` and exchanged until the maximum over the whole grid is
attained on the active set (a Remez-style exchange). They start from L2 fits. Both the
maximum and the RMS error are reported; the RMS is the continuous one,
``sqrt(int_0^{pi/2} r**2 dtheta / (pi/2))`` by the trapezoid rule on the grid. A minimax
fit trades some RMS for a lower maximum.

Parametrisation and equivalent parameters
-----------------------------------------
With ``D = pi/2 - theta0``, ``s = (theta - theta0) / D`` and ``L = ln(1 + 1/lambda)``,
the definition of ``theta0`` gives ``c D**k = L``, so the curve is exactly::

    G1 ~ 1 - lambda * expm1(L s**k),   s in [0, 1] on [theta0, pi/2]

It depends on ``(lambda, theta0, k)`` only; ``c = L / D**k`` is a derived scale. This is
why the published ``log c`` spans 117 decades: ``log c = log L - k log D`` is ``k``
times the log of an O(1) number, so moderate changes of ``theta0`` at large ``k`` move
``c`` by many decades while the curve hardly changes. The optimiser works in
``z = (ln lambda, ln b, ln k)`` with the grazing rate ``b = k / D``: with
``w = pi/2 - theta``, ``s**k = (1 - w b / k)**k -> exp(-w b)`` as ``k -> inf``, so

* for large ``k`` the curve depends on ``(lambda, b)`` only, up to ``O(w**2 b**2 / k)``;
  pairs ``(k, theta0)`` with the same ``k / (pi/2 - theta0)`` are effectively equivalent
  (for large ``k``, ``c`` matters only through ``theta0``, and ``theta0`` only through
  ``b``), which keeps that valley axis-aligned in ``z``;
* for ``lambda >> 1``, ``L = 1/lambda + O(lambda**-2)`` and the curve tends to
  ``1 - s**k``: large ``lambda`` are equivalent up to ``O(1/lambda)``;
* for ``lambda -> 0`` (``L -> inf``) and ``k -> inf`` together, the curve tends to
  ``1 - exp(-L (1 - exp(-w b)))``, a two-parameter family; some minimax optima of the
  exact SGD curves lie towards that corner, and so do published rows (``lambda`` down
  to 5e-8, ``k`` up to 856).

Because optima can sit at infinity along these directions, the fit is bounded:
``lambda`` in :data:`LAMBDA_BOUNDS`, ``k`` in :data:`K_BOUNDS`, ``b`` in
:data:`B_BOUNDS`, and ``|log10 c| <= ``:data:`LOG10_C_MAX` so that ``c`` is a finite,
normal float64 (the reported ``(lambda, c, k)`` can be plugged into any float64
implementation of the formula). ``theta0`` is not bounded: it is often negative, and
below ``-pi/2`` where the curve is in its exponential (large ``k``) regime.

Multi-start design
------------------
Deterministic: a 9 x 7 grid of ``(ln lambda, ln k)`` (``lambda`` from 8e-7 to 1.6e5,
``k`` from 2 to 800), each completed by the ``b`` that puts the curve's half-value point
``G1 = 1/2`` where the target has it. All 63 starts get a batched, bound-projected
Levenberg-Marquardt L2 fit on about 128 grid points; the ``n_polish`` (3) best results by
max error on the full grid, at least 0.5 apart in ``z``, are polished to minimax and the
best is returned. The landscape has several basins (small ``k`` with ``theta0`` near
``pi/2``, and large ``k`` with small ``lambda``), so one local fit is not enough. A warm
start (:func:`propagate`) skips the design and polishes the given fit directly.

Angles in radians. The exact target is :func:`sgdstat.models.sgd.sgd_G1`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import pandas as pd
from scipy import integrate, optimize

__all__ = [
    "LAMBDA_BOUNDS",
    "K_BOUNDS",
    "B_BOUNDS",
    "LOG10_C_MAX",
    "COMPARISON_COLUMNS",
    "G1Fit",
    "G1Propagation",
    "theta_grid",
    "fit_g1_curve",
    "fit_g1",
    "fit_g1_curves",
    "exact_g1_draws",
    "propagate",
    "compare_with_published",
    "comparison_stats",
    "comparison_summary",
]

LAMBDA_BOUNDS = (1e-9, 1e9)
"""Bounds of lambda (dimensionless); the published values span 4.5e-8 .. 1.5e7."""
K_BOUNDS = (1.0, 1000.0)
"""Bounds of the exponent k; the published values span 5.6 .. 856."""
B_BOUNDS = (1e-3, 1e8)
"""Bounds of the grazing rate ``b = k / (pi/2 - theta0)``, 1/rad."""
LOG10_C_MAX = 300.0
"""Largest allowed ``|log10 c|``, so that ``c`` is a normal float64."""

COMPARISON_COLUMNS = (
    "material", "channel", "lambda", "c", "k", "theta0", "max_err", "rms_err",
    "published_max_err", "published_rms_err",
)
"""Columns of :func:`compare_with_published` (and of its CSV)."""

_HALF_PI = 0.5 * np.pi
_LN10 = np.log(10.0)
_LO = np.log([LAMBDA_BOUNDS[0], B_BOUNDS[0], K_BOUNDS[0]])
_HI = np.log([LAMBDA_BOUNDS[1], B_BOUNDS[1], K_BOUNDS[1]])
_DESIGN_LN_LAMBDA = np.linspace(-14.0, 12.0, 9)
_DESIGN_LN_K = np.log([2.0, 5.0, 12.0, 30.0, 80.0, 250.0, 800.0])
#: Steps of the batched L2 fit of the design.
_L2_ITERATIONS = 20
#: About this many grid points (every few of the grid) enter the batched L2 fit.
_L2_POINTS = 128
#: Minimal distance in z between two L2 results polished to minimax.
_MIN_START_DISTANCE = 0.5
#: A max error this small is exact up to rounding (G1 is in [0, 1]).
_EXACT = 1e-13
#: Exchange rounds of the minimax polish; each adds the new extrema to the active set.
_MAX_ROUNDS = 8
#: Extrema of |r| above this fraction of the maximum enter the active set.
_PEAK_FRACTION = 0.3
#: Grid neighbours on each side of an extremum that enter the active set with it.
_PEAK_HALO = 3
#: Reference points of the Remez exchange: one more than the three parameters.
_REMEZ_POINTS = 4
#: Newton steps (each followed by an exchange) of the batched Remez fits.
_REMEZ_ITERATIONS = 30
#: A batched fit is certified when the grid's max error is within this fraction of the
#: smallest error on its alternation points (the minimax polish's own tolerance).
_REMEZ_RTOL = 1e-6
#: Largest Newton step in z of the batched Remez fits (a longer one is shortened).
_REMEZ_MAX_STEP = 1.0
#: A batched Remez row that ends this many steps in a row on a bound is given up (a row
#: on a bound is never certified; it is left to the other starts and the SLSQP polish).
_REMEZ_BOUND_STEPS = 3
#: Starts of :func:`fit_g1_curves` closer than this in z are one start (polishes from
#: different designs often converge to the same point).
_SAME_START = 1e-9
#: Neighbours whose fits start a row's refit in the sweeps of :func:`fit_g1_curves`.
_NEIGHBOURS = 4
#: Most sweeps of those refits.
_SWEEPS = 3


@dataclass(frozen=True)
class G1Fit:
    """Fitted G1 approximation for one ``(alpha, p)``.

    Attributes
    ----------
    lam : float
        lambda (``lambda`` is a Python keyword; :meth:`to_dict` uses ``"lambda"``).
    c : float
        c, rad**-k (finite: ``|log10 c| <= LOG10_C_MAX``).
    log10_c : float
        log10 of c, computed without forming c.
    k : float
        Exponent k.
    theta0 : float
        Onset angle, radians (may be negative).
    max_err : float
        Maximum absolute error against the target over the grid.
    rms_err : float
        Continuous RMS error over ``[0, pi/2]`` (trapezoid rule on the grid).
    n_starts : int
        Number of local optimisations run.
    status : str
        ``"converged"`` when the minimax polish converged with the maximum over the whole
        grid attained on its active set (or the max error is at rounding level, below
        1e-13); otherwise a short reason, e.g.
        ``"slsqp: Iteration limit reached"`` (the best point found is still returned).
    """

    lam: float
    c: float
    log10_c: float
    k: float
    theta0: float
    max_err: float
    rms_err: float
    n_starts: int
    status: str

    def to_dict(self) -> dict:
        """The fields as a dict with keys ``lambda, c, log10_c, k, theta0, max_err,
        rms_err, n_starts, status``."""
        return {
            "lambda": self.lam,
            "c": self.c,
            "log10_c": self.log10_c,
            "k": self.k,
            "theta0": self.theta0,
            "max_err": self.max_err,
            "rms_err": self.rms_err,
            "n_starts": self.n_starts,
            "status": self.status,
        }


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


def theta_grid(n_uniform: int = 1025, n_log: int = 1024, w_min: float = 1e-7) -> np.ndarray:
    """The dense evaluation grid on ``[0, pi/2]``, ascending, radians.

    The union of ``n_uniform`` equispaced angles and ``n_log`` angles whose distance to
    grazing ``pi/2 - theta`` is geometric from ``w_min`` to ``pi/2``, plus ``pi/2``.
    The geometric part resolves the drop of G1 near grazing, which for the smallest
    published ``alpha`` (1.6e-5) happens within about 1e-3 rad of ``pi/2``.

    Parameters
    ----------
    n_uniform : int
        Number of equispaced angles (including both ends).
    n_log : int
        Number of angles geometric in ``pi/2 - theta``.
    w_min : float
        Smallest positive ``pi/2 - theta``, radians.

    Returns
    -------
    theta : ndarray, shape (n,)
        Unique sorted angles, ``theta[0] = 0``, ``theta[-1] = pi/2``.
    """
    w = np.concatenate(
        [[0.0], np.geomspace(w_min, _HALF_PI, n_log), np.linspace(0.0, _HALF_PI, n_uniform)]
    )
    return np.unique(_HALF_PI - np.unique(w))


@lru_cache(maxsize=1)
def _default_theta() -> np.ndarray:
    grid = theta_grid()
    grid.setflags(write=False)
    return grid


def _shape(w, z, jac=True):
    """The approximation and its Jacobian in ``z = (ln lambda, ln b, ln k)``.

    ``w = pi/2 - theta``; ``g = 1 - lambda expm1(L t)``, ``t = s**k = (1 - w b/k)**k`` for
    ``w < k/b`` (``theta > theta0``), ``g = 1`` otherwise. Returns ``g`` (shape of ``w``)
    and, with ``jac``, ``J`` of shape ``w.shape + (3,)``.
    """
    lam, b, k = np.exp(z)
    ell = np.log1p(1.0 / lam)
    q = w * (b / k)
    inside = q < 1.0
    q = np.where(inside, q, 0.0)
    ln_t = k * np.log1p(-q)
    t = np.exp(ln_t)
    em1 = np.expm1(ell * t)
    g = np.where(inside, 1.0 - lam * em1, 1.0)
    if not jac:
        return g
    e = em1 + 1.0
    kq_s = k * q / (1.0 - q)
    dg_dln_t = -lam * ell * e * t
    jac_z = np.stack(
        [
            -lam * em1 + lam * e * t / (lam + 1.0),
            -dg_dln_t * kq_s,
            dg_dln_t * (ln_t + kq_s),
        ],
        axis=-1,
    )
    return g, np.where(inside[..., None], jac_z, 0.0)


def _log_c(z):
    """Natural log of c for ``z = (ln lambda, ln b, ln k)`` and its gradient."""
    lam, b, k = np.exp(z)
    ell = np.log1p(1.0 / lam)
    ln_d = z[2] - z[1]
    grad = np.array([-1.0 / ((lam + 1.0) * ell), k, -k * (ln_d + 1.0)])
    return np.log(ell) - k * ln_d, grad


def _z_from_params(lam, k, theta0):
    return np.log([lam, k / (_HALF_PI - theta0), k])


def _rms(theta, r):
    return float(np.sqrt(integrate.trapezoid(r * r, theta) / (theta[-1] - theta[0])))


def _check_curve(theta, target):
    theta = np.asarray(theta, dtype=float)
    target = np.asarray(target, dtype=float)
    if theta.ndim != 1 or theta.shape != target.shape or theta.size < 8:
        raise ValueError("theta and target must be 1-D arrays of the same length (>= 8)")
    if not (np.all(np.isfinite(theta)) and np.all(np.isfinite(target))):
        raise ValueError("theta and target must be finite")
    if np.any(np.diff(theta) <= 0) or theta[0] < 0 or theta[-1] > _HALF_PI:
        raise ValueError("theta must be strictly increasing within [0, pi/2]")
    return theta, target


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


def _feasible(z, rtol=1e-9):
    """Whether ``z`` meets ``|log10 c| <= LOG10_C_MAX``."""
    return abs(_log_c(z)[0]) <= LOG10_C_MAX * _LN10 * (1 + rtol)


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


def _alternation(r):
    """Remez references: four alternating extrema of each row of ``r``, shape (m, n).

    A row's extrema are the largest ``|r|`` of each run of one sign (values at or below
    ``_EXACT`` take the sign before them, so rounding noise on flat parts makes no runs).
    Of the windows of four consecutive extrema that hold the largest, the one with the
    largest smallest ``|r|`` is returned: grid indices ``(m, 4)``, ascending, and a mask
    of the rows that have four extrema.
    """
    m, n = r.shape
    a = np.abs(r)
    sig = a > _EXACT
    first = np.argmax(sig, axis=1)[:, None]
    src = np.maximum.accumulate(np.where(sig, np.arange(n), -1), axis=1)
    sign = np.sign(np.take_along_axis(r, np.where(src < 0, first, src), axis=1))
    a = np.where(sig, a, 0.0).ravel()
    new_run = np.ones((m, n), dtype=bool)
    new_run[:, 1:] = sign[:, 1:] != sign[:, :-1]
    starts = np.flatnonzero(new_run)
    run_max = np.maximum.reduceat(a, starts)
    label = np.cumsum(new_run.ravel()) - 1
    hits = np.flatnonzero(a == run_max[label])
    run_arg = hits[np.unique(label[hits], return_index=True)[1]] % n
    count = np.bincount(starts // n, minlength=m)
    offset = np.cumsum(count) - count
    top = np.lexsort((-run_max, starts // n))[offset] - offset
    best, first_run = np.full(m, -1.0), np.zeros(m, dtype=int)
    window = np.arange(_REMEZ_POINTS)
    for shift in range(_REMEZ_POINTS):
        lo = top - shift
        ok = (lo >= 0) & (lo + _REMEZ_POINTS <= count)
        lo = np.where(ok, lo, 0)
        idx = np.minimum(offset[:, None] + lo[:, None] + window, run_max.size - 1)
        low = np.where(ok, run_max[idx].min(axis=1), -1.0)
        better = low > best
        best, first_run = np.where(better, low, best), np.where(better, lo, first_run)
    idx = np.minimum(offset[:, None] + first_run[:, None] + window, run_max.size - 1)
    return run_arg[idx], best > 0


def _remez_batch(w, y, z0):
    """Minimax fits of many targets at once by the Remez exchange (vectorised over rows).

    Each row solves ``r(x_i; z) = s_i E`` on its four alternating reference points by
    Newton's method (a step in z at most ``_REMEZ_MAX_STEP``), with an exchange of the
    references (:func:`_alternation`) after every step. A row is certified when the max
    error over the grid is within ``_REMEZ_RTOL`` of its smallest reference error, so
    by de la Vallee Poussin's bound it is that close to the minimax error of its local
    linearisation (the same criterion as the SLSQP polish, :func:`_minimax`), inside
    the bounds and the ``|log10 c|`` constraint. A row that ends
    :data:`_REMEZ_BOUND_STEPS` steps in a row on a bound is given up (uncertified).

    Parameters
    ----------
    w : ndarray, shape (n,)
        ``pi/2 - theta`` of the grid.
    y : ndarray, shape (m, n)
        Targets.
    z0 : ndarray, shape (m, 3)
        Starts in ``(ln lambda, ln b, ln k)``, e.g. L2 fits (the residual of a start
        must have four sign runs).

    Returns
    -------
    z : ndarray, shape (m, 3)
    ok : ndarray of bool, shape (m,)
        Rows certified as above; the others are left to the SLSQP polish.
    """
    m = y.shape[0]
    z = np.clip(np.asarray(z0, dtype=float), _LO, _HI)
    ok = np.zeros(m, dtype=bool)
    on_bound = np.zeros(m, dtype=int)
    live = np.arange(m)
    for _ in range(_REMEZ_ITERATIONS + 1):
        zl = z[live]
        r = _shape(w[None, :], zl.T[:, :, None], jac=False) - y[live]
        ref, alternates = _alternation(r)
        r_ref = np.take_along_axis(r, ref, axis=1)
        level = np.abs(r_ref).min(axis=1)
        lam, b, k = np.exp(zl.T)
        log_c = np.log(np.log1p(1.0 / lam)) - k * (zl[:, 2] - zl[:, 1])
        inside = (np.all((zl > _LO) & (zl < _HI), axis=1)
                  & (np.abs(log_c) <= LOG10_C_MAX * _LN10))
        done = alternates & inside & (np.abs(r).max(axis=1) <= (1.0 + _REMEZ_RTOL) * level)
        ok[live[done]] = True
        keep = alternates & ~done
        live, zl, ref, r_ref = live[keep], zl[keep], ref[keep], r_ref[keep]
        if live.size == 0:
            break
        s = np.sign(r_ref)
        jac = _shape(w[ref], zl.T[:, :, None])[1]
        e = np.abs(r_ref).mean(axis=1, keepdims=True)
        a = np.concatenate([jac, -s[..., None]], axis=-1)
        rhs = -(r_ref - s * e)[..., None]
        solvable = np.abs(np.linalg.det(a)) > 0.0
        step = np.zeros((live.size, 3))
        if solvable.any():
            step[solvable] = np.linalg.solve(a[solvable], rhs[solvable])[:, :3, 0]
        longest = np.abs(step).max(axis=1, keepdims=True)
        step *= np.minimum(1.0, _REMEZ_MAX_STEP / np.maximum(longest, 1e-300))
        z[live] = np.clip(zl + step, _LO, _HI)
        bound = np.any((z[live] <= _LO) | (z[live] >= _HI), axis=1)
        on_bound[live] = np.where(bound, on_bound[live] + 1, 0)
        live = live[solvable & np.all(np.isfinite(step), axis=1)
                    & (on_bound[live] < _REMEZ_BOUND_STEPS)]
    return z, ok


def _result(theta, y, z, n_starts, status):
    lam, b, k = np.exp(z)
    theta0 = _HALF_PI - k / b
    r = _shape(_HALF_PI - theta, z, jac=False) - y
    log10_c = _log_c(z)[0] / _LN10
    return G1Fit(
        lam=float(lam),
        c=float(np.power(10.0, log10_c)),
        log10_c=float(log10_c),
        k=float(k),
        theta0=float(theta0),
        max_err=float(np.abs(r).max()),
        rms_err=_rms(theta, r),
        n_starts=int(n_starts),
        status=status,
    )


def fit_g1_curve(theta, target, *, n_polish: int = 3, start: G1Fit | None = None) -> G1Fit:
    """Minimax fit of the G1 approximation to a given curve.

    Parameters
    ----------
    theta : array_like, shape (n,)
        Strictly increasing angles in ``[0, pi/2]``, radians (e.g. :func:`theta_grid`).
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


def _distinct(points):
    """``points`` (each shape (3,)) without those within :data:`_SAME_START` of an earlier
    one: the same start gives the same batched fits."""
    kept: list = []
    for z in points:
        if all(np.linalg.norm(z - other) > _SAME_START for other in kept):
            kept.append(z)
    return kept


def fit_g1_curves(theta, targets, *, starts, coords=None, n_polish: int = 3) -> list[G1Fit]:
    """Minimax fits of many curves, started from fits of curves like them.

    1. Every row from every start: a batched L2 fit (:func:`_l2_batch`), then the batched
       Remez exchange (:func:`_remez_batch`); a row keeps its best certified fit.
    2. Rows without one, in turn: the multi-start fit of :func:`fit_g1_curve` (design
       and SLSQP polish) of the first, whose polished results start batched fits of the
       rows still without one (a posterior's draws off the starts' basin share another).
       The first keeps its multi-start fit unless a batched fit is better.
    3. With ``coords``: every row is refitted from the fits of its
       :data:`_NEIGHBOURS` nearest rows that have a lower error and lie in another basin
       (farther than :data:`_MIN_START_DISTANCE` in z), until no row improves (at most
       :data:`_SWEEPS` sweeps). This carries the better basins of a wide posterior to
       the draws around them.

    Parameters
    ----------
    theta : array_like, shape (n,)
        Grid, radians (as in :func:`fit_g1_curve`).
    targets : array_like, shape (m, n)
        Curves on ``theta``.
    starts : sequence of G1Fit
        Fits of curves like them (e.g. the polished multi-start results at the posterior
        median).
    coords : array_like, shape (m, d), optional
        Coordinates of the rows for step 3 (e.g. the draws' scaled ``(ln alpha, p)``).
    n_polish : int
        Minimax polishes of a multi-start fit.

    Returns
    -------
    list of G1Fit, length m
        ``n_starts`` is 1 for a batched fit, the design size for a multi-start fit.

    Raises
    ------
    ValueError
        If the arrays are malformed.
    """
    targets = np.asarray(targets, dtype=float)
    if targets.ndim != 2:
        raise ValueError("targets must have shape (m, theta.size)")
    theta, _ = _check_curve(theta, targets[0])
    if targets.shape[1] != theta.size or not np.all(np.isfinite(targets)):
        raise ValueError("targets must be finite, with one value per angle of theta")
    w = _HALF_PI - theta
    m = len(targets)
    stride = max(1, w.size // _L2_POINTS)
    z = np.zeros((m, 3))
    err = np.full(m, np.inf)
    own: dict[int, G1Fit] = {}  # multi-start fits, kept unless a batched fit is better

    def batched(rows, z0, l2=True):
        if l2:
            z0 = _l2_batch(w[::stride], targets[rows, ::stride], z0)
        zr, ok = _remez_batch(w, targets[rows], z0)
        e = np.abs(_shape(w[None, :], zr.T[:, :, None], jac=False) - targets[rows]).max(axis=1)
        better = ok & (e < err[rows] * (1.0 - 1e-9))
        z[rows[better]], err[rows[better]] = zr[better], e[better]
        for i in rows[better]:
            own.pop(int(i), None)
        return better.any()

    everyone = np.arange(m)
    for z_start in _distinct([_z_from_params(f.lam, f.k, f.theta0) for f in starts]):
        batched(everyone, np.tile(z_start, (m, 1)))
    while np.isinf(err).any():
        rows = np.flatnonzero(np.isinf(err))
        polished, n_design = _multistart(w, targets[rows[0]], n_polish)
        zb, _, status = _best(polished)
        own[int(rows[0])] = _result(theta, targets[rows[0]], zb, n_design, status)
        z[rows[0]], err[rows[0]] = zb, own[int(rows[0])].max_err
        for zp in _distinct([zp for zp, _, _ in polished]):
            batched(rows, np.tile(zp, (rows.size, 1)))
    if coords is not None and m > 1:
        coords = np.asarray(coords, dtype=float).reshape(m, -1)
        dist = np.linalg.norm(coords[:, None, :] - coords[None, :, :], axis=-1)
        np.fill_diagonal(dist, np.inf)
        nearest = np.argsort(dist, axis=1)[:, :_NEIGHBOURS]
        for _ in range(_SWEEPS):
            improved = False
            for src in nearest.T:
                rows = np.flatnonzero((err[src] < err) & (
                    np.linalg.norm(z[src] - z, axis=1) >= _MIN_START_DISTANCE))
                if rows.size:
                    improved |= batched(rows, z[src[rows]], l2=False)
            if not improved:
                break
    return [own[i] if i in own else _result(theta, targets[i], z[i], 1, "converged")
            for i in range(m)]


def _check_sgd(alpha, p):
    alpha, p = np.asarray(alpha, dtype=float), np.asarray(p, dtype=float)
    if not (np.all(np.isfinite(alpha)) and np.all(alpha > 0)
            and np.all(np.isfinite(p)) and np.all(p >= 0)):
        raise ValueError("SGD parameters need finite alpha > 0 and p >= 0")


def _exact_g1(theta, alpha, p):
    from sgdstat.models.sgd import sgd_G1

    return sgd_G1(theta, alpha, p)


_INTERP_NODES = (7, 13)
"""Chebyshev-Lobatto nodes per axis of the interpolated exact G1 of many draws, tried in
turn; the nodes are nested (every other node of 13 is one of 7), so the finer grid
reuses the coarser grid's curves."""
_INTERP_CHECKS = 8
"""Draws at which the interpolated exact G1 is checked against the quadrature."""
_INTERP_TOL = 1e-10
"""Largest accepted ``|G1|`` error of the interpolation at the checked draws (the exact
G1's own error is about 1e-14; fitted approximations miss it by 1e-4 to 1e-2)."""
_INTERP_REFINE = 1e-5
"""The finer grid is tried only when the coarser one missed the checks by at most this:
on posterior-sized boxes its error then falls below :data:`_INTERP_TOL` (alum-bronze
stand-in, full grid: 1.4e-7 with 7 nodes, 4.7e-13 with 13); further off, the
quadrature of every draw costs less. It decides the cost only, never the accuracy."""


def _lobatto(lo: float, hi: float, n: int):
    """Chebyshev-Lobatto nodes on ``[lo, hi]`` and their barycentric weights."""
    j = np.arange(n)
    nodes = 0.5 * (lo + hi) - 0.5 * (hi - lo) * np.cos(np.pi * j / (n - 1))
    weights = (-1.0) ** j * np.where((j == 0) | (j == n - 1), 0.5, 1.0)
    return nodes, weights


def _barycentric(x, nodes, weights):
    """Lagrange basis of ``nodes`` at the points ``x``, shape (x.size, nodes.size)."""
    d = x[:, None] - nodes[None, :]
    hit = d == 0.0
    d = np.where(hit, 1.0, d)
    basis = weights / d
    basis /= basis.sum(axis=1, keepdims=True)
    rows = hit.any(axis=1)
    basis[rows] = hit[rows].astype(float)  # a point on a node takes that node's value
    return basis


def exact_g1_draws(theta, alpha, p) -> np.ndarray:
    """Exact SGD ``G1(theta)`` for many draws of ``(alpha, p)``, shape (n, theta.size).

    Posterior draws fill a small box of ``(ln alpha, p)``, over which ``G1`` is smooth: it
    is interpolated (tensor Chebyshev-Lobatto, :data:`_INTERP_NODES` per axis, one node
    on an axis of zero width) from exact curves at the nodes. The interpolation is
    checked against the quadrature at :data:`_INTERP_CHECKS` draws spread over the box;
    if it misses any by more than :data:`_INTERP_TOL` the finer grid is tried (see
    :data:`_INTERP_REFINE`), and after that every draw is computed exactly. The checked
    draws keep their exact curves.

    Parameters
    ----------
    theta : array_like, shape (m,)
        Angles, radians.
    alpha, p : array_like, shape (n,)
        Draws (``alpha > 0``, ``p >= 0``).

    Returns
    -------
    ndarray, shape (n, m)
    """
    theta = np.asarray(theta, dtype=float)
    alpha, p = np.asarray(alpha, dtype=float), np.asarray(p, dtype=float)
    x = np.stack([np.log(alpha), p])
    spans = [(float(v.min()), float(v.max())) for v in x]
    # checks: the draws at the extremes of each coordinate, then spread by rank
    order = np.argsort(x[0] + 1e-3 * x[1])
    picks = np.unique(np.concatenate([
        [np.argmin(x[0]), np.argmax(x[0]), np.argmin(x[1]), np.argmax(x[1])],
        order[np.linspace(0, alpha.size - 1, _INTERP_CHECKS - 4).astype(int)],
    ]))
    exact, coarser = None, None
    for n_nodes in _INTERP_NODES:
        axes = [_lobatto(lo, hi, n_nodes) if hi > lo else (np.array([lo]), None)
                for lo, hi in spans]
        shape = (axes[0][0].size, axes[1][0].size)
        if alpha.size <= shape[0] * shape[1] + _INTERP_CHECKS:
            break
        la, pp = np.meshgrid(axes[0][0], axes[1][0], indexing="ij")
        grid = np.empty(shape + (theta.size,))
        new = np.ones(shape, dtype=bool)
        if coarser is not None:
            nested = tuple(slice(None) if w is None else slice(None, None, 2) for _, w in axes)
            grid[nested], new[nested] = coarser, False
        grid[new] = _exact_g1(theta[None, :], np.exp(la[new])[:, None], pp[new][:, None])
        bases = [np.ones((alpha.size, 1)) if w is None else _barycentric(v, nodes, w)
                 for v, (nodes, w) in zip(x, axes, strict=True)]
        out = np.einsum("ia,ib,abt->it", bases[0], bases[1], grid)
        if exact is None:
            exact = _exact_g1(theta[None, :], alpha[picks, None], p[picks, None])
        miss = np.max(np.abs(out[picks] - exact))
        if miss <= _INTERP_TOL:
            out[picks] = exact
            return out
        if not miss <= _INTERP_REFINE:
            break
        coarser = grid
    return _exact_g1(theta[None, :], alpha[:, None], p[:, None])


def fit_g1(alpha: float, p: float, *, theta=None, n_polish: int = 3,
           start: G1Fit | None = None) -> G1Fit:
    """Fit the G1 approximation to the exact SGD ``G1(theta; alpha, p)``.

    Parameters
    ----------
    alpha, p : float
        SGD parameters (``alpha > 0``, ``p >= 0``).
    theta : array_like, optional
        Fit and evaluation grid, radians; default :func:`theta_grid`.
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


def propagate(alpha_draws, p_draws, *, theta=None, band_theta=None, level: float = 0.95,
              n_polish: int = 3) -> G1Propagation:
    """Fit the G1 approximation for each posterior draw of ``(alpha, p)``.

    The polished results of a multi-start fit at the posterior median of ``(alpha, p)``
    (the best is ``reference``) start the batched fits of all draws
    (:func:`fit_g1_curves`: L2, then the Remez exchange; draws it does not certify get
    multi-start fits, and every draw is refitted from better fits of its neighbours in
    ``(ln alpha, p)`` scaled by their spreads). The exact curves come from
    :func:`exact_g1_draws` (interpolated over the draws' box when that is checked to
    1e-10).

    Parameters
    ----------
    alpha_draws, p_draws : array_like, shape (n,)
        Posterior draws (``alpha > 0``, ``p >= 0``).
    theta : array_like, optional
        Fit grid, radians; default :func:`theta_grid`.
    band_theta : array_like, optional
        Angles of the pointwise band, radians; default ``theta``.
    level : float
        Probability of the equal-tailed intervals and of the pointwise band.
    n_polish : int
        Minimax polishes of each multi-start fit (see :func:`fit_g1_curve`).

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


def compare_with_published(*, rows=None, theta=None, n_polish: int = 3) -> pd.DataFrame:
    """Refit the approximation for the published ``(alpha, p)`` and compare errors.

    For each row of :func:`sgdstat.data.reference.published_sgd` the exact ``G1`` is
    evaluated on ``theta``; our minimax fit and the published ``(lambda, c, k)`` of
    :func:`sgdstat.data.reference.published_g1` are measured against it on the same grid.

    Parameters
    ----------
    rows : sequence of int, optional
        Row positions (0..299) to compare; default all 300.
    theta : array_like, optional
        Grid, radians; default :func:`theta_grid`.
    n_polish : int
        Minimax polishes per row (see :func:`fit_g1_curve`).

    Returns
    -------
    pandas.DataFrame
        Columns ``material, channel, lambda, c, k, theta0, max_err, rms_err,
        published_max_err, published_rms_err``, one row per compared row, in table
        order (index = row position).
    """
    from sgdstat.data.reference import published_g1, published_sgd
    from sgdstat.models.g1_approx import g1_approx

    sgd, g1 = published_sgd(), published_g1()
    if not (sgd[["material", "channel"]].equals(g1[["material", "channel"]])):
        raise RuntimeError("published SGD and G1 tables are not aligned")
    theta = _default_theta() if theta is None else np.asarray(theta, dtype=float)
    rows = range(len(sgd)) if rows is None else rows
    out = []
    for i in rows:
        y = _exact_g1(theta, sgd["alpha"].iloc[i], sgd["p"].iloc[i])
        fit = fit_g1_curve(theta, y, n_polish=n_polish)
        pub = g1_approx(theta, g1["lambda"].iloc[i], g1["c"].iloc[i], g1["k"].iloc[i]) - y
        out.append({
            "material": sgd["material"].iloc[i],
            "channel": sgd["channel"].iloc[i],
            "lambda": fit.lam,
            "c": fit.c,
            "k": fit.k,
            "theta0": fit.theta0,
            "max_err": fit.max_err,
            "rms_err": fit.rms_err,
            "published_max_err": float(np.abs(pub).max()),
            "published_rms_err": _rms(theta, pub),
        })
    return pd.DataFrame(out, index=list(rows), columns=list(COMPARISON_COLUMNS))


def comparison_stats(table: pd.DataFrame) -> dict:
    """Share of rows where our max error is not above the published one, and the
    median ratio ours / published.

    Parameters
    ----------
    table : pandas.DataFrame
        Output of :func:`compare_with_published` (or that CSV read back).

    Returns
    -------
    dict
        ``n_rows``, ``share_not_worse`` (in [0, 1]), ``median_ratio`` (of max errors),
        ``median_rms_ratio``.
    """
    ratio = table["max_err"] / table["published_max_err"]
    return {
        "n_rows": int(len(table)),
        "share_not_worse": float((table["max_err"] <= table["published_max_err"]).mean()),
        "median_ratio": float(ratio.median()),
        "median_rms_ratio": float((table["rms_err"] / table["published_rms_err"]).median()),
    }


def comparison_summary(table: pd.DataFrame) -> str:
    """One-line summary of :func:`comparison_stats`."""
    s = comparison_stats(table)
    return (
        f"g1fit vs published: max error <= published on {100 * s['share_not_worse']:.1f}% "
        f"of {s['n_rows']} rows; median ratio ours/published {s['median_ratio']:.3f} "
        f"(max error), {s['median_rms_ratio']:.3f} (RMS)"
    )
