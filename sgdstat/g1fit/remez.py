"""Minimax fits of many curves at once: the batched Remez exchange, started from fits of
curves like them (the G1 refit over posterior draws)."""

from __future__ import annotations

import numpy as np

from sgdstat.g1fit.curve import (
    _EXACT,
    _HALF_PI,
    _HI,
    _LN10,
    _LO,
    LOG10_C_MAX,
    G1Fit,
    _check_curve,
    _result,
    _shape,
    _z_from_params,
)
from sgdstat.g1fit.minimax import _L2_POINTS, _MIN_START_DISTANCE, _best, _l2_batch, _multistart

__all__ = ["fit_g1_curves"]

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
    linearisation (the same criterion as the SLSQP polish, :func:`~.minimax._minimax`), inside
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

    1. Every row from every start: a batched L2 fit (:func:`~.minimax._l2_batch`), then the batched
       Remez exchange (:func:`_remez_batch`); a row keeps its best certified fit.
    2. Rows without one, in turn: the multi-start fit of :func:`~.minimax.fit_g1_curve` (design
       and SLSQP polish) of the first, whose polished results start batched fits of the
       rows still without one (a posterior's draws off the starts' basin share another).
       The first keeps its multi-start fit unless a batched fit is better.
    3. With ``coords``: every row is refitted from the fits of its
       :data:`_NEIGHBOURS` nearest rows that have a lower error and lie in another basin
       (farther than :data:`~.minimax._MIN_START_DISTANCE` in z), until no row improves (at most
       :data:`_SWEEPS` sweeps). This carries the better basins of a wide posterior to
       the draws around them.

    Parameters
    ----------
    theta : array_like, shape (n,)
        Grid, radians (as in :func:`~.minimax.fit_g1_curve`).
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
