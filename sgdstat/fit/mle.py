"""Maximum-likelihood fits of one channel with IPOPT (CasADi, exact derivatives).

Procedure of :func:`fit_channel` (documented in ``docs/likelihood.md``):

1. **Design of starts.** A deterministic grid of candidate lobe shapes (the model's
   ``start_grid``, :mod:`sgdstat.models.registry`: ``log alpha x p`` for SGD, ``log m`` for
   Beckmann, ``log alpha`` for GGX). At each shape the model is linear in
   ``(rho_d, rho_s, rho_s F0, rho_s F1)``; a bounded linear least-squares solve (rows
   scaled by ``1 / (3 y^(2/3))``, the derivative of the cube root, so it approximates the
   cube-root residual) gives ``rho_d, rho_s, F0, F1``, then projected onto the constraints.
2. **Multi-start** on a stratified subsample (:func:`sgdstat.data.reductions.subsample` of
   ``subsample`` samples, default the schema's ``fit.subsample``; all data when smaller):
   the candidates are ranked by their objective and IPOPT runs from the best
   :data:`N_STARTS`; the best optimum wins and the starts summary counts the runs within
   ``1e-6`` relative of it.
3. **Polish** the best optimum on a larger stratified subsample (``intermediate=50000``)
   and then on all samples (warm-started IPOPT; skipped when the subsample is the data).
4. **Noise parameters** (closed form for the Gaussian kinds, jointly optimised for
   Student-t) and the **Laplace** covariance (:mod:`sgdstat.fit.laplace`).

The pieces live in their own modules: the result (:mod:`sgdstat.fit.result`), the NLP and
its solver cache (:mod:`sgdstat.fit.ipopt`), the start design (:mod:`sgdstat.fit.starts`)
and the active-set polish (:mod:`sgdstat.fit.active_set`).
"""

from __future__ import annotations

import math
import time
import warnings

import numpy as np

from sgdstat.config import DEFAULTS
from sgdstat.fit.active_set import POLISH_OPTIONS, polish, refine_active
from sgdstat.fit.ipopt import IpoptProblem
from sgdstat.fit.likelihood import Likelihood
from sgdstat.fit.result import FitConvergenceWarning, FitResult
from sgdstat.fit.starts import start_points
from sgdstat.fit.transforms import parameter_space

__all__ = [
    "N_STARTS",
    "RELATIVE_TIE",
    "fit_channel",
    "objective_at",
]

N_STARTS = 4
"""IPOPT runs from the best ``N_STARTS`` candidates (ranked by their linear-start objective)."""

RELATIVE_TIE = 1e-6
"""Starts whose objective is within this relative distance of the best count as reaching it."""


def _opt_names(likelihood: Likelihood):
    space = likelihood.space
    return space.names if likelihood.kind == "student_t_cbrt" else space.model_names


def _natural_from(problem: IpoptProblem, y, fixed: dict) -> dict:
    space = problem.likelihood.space
    full = space.to_box({n: fixed.get(n, 1.0) for n in space.names})
    full[problem.index] = y
    nat = space.box_to_natural(full)
    return {n: float(v) for n, v in space.project(nat).items()}


def objective_at(likelihood: Likelihood, model_params: dict, *, ipopt=None,
                 engine: str = "auto") -> tuple[float, dict]:
    """Objective at given model parameters, noise parameters profiled out.

    Gaussian kinds: the objective does not involve ``sigma``; its maximum-likelihood
    value is closed form. Student-t: ``(sigma, nu)`` optimised by IPOPT.

    Returns
    -------
    objective : float
    noise : dict
        The profiled noise parameters.
    """
    L = likelihood
    nat = {n: float(model_params[n]) for n in L.space.model_names}
    sigma = L.gaussian_sigma(nat)
    if L.kind != "student_t_cbrt":
        return float(L.objective(nat)), {"sigma": sigma}
    start = {**nat, "sigma": max(sigma, 1e-12), "nu": float(np.clip(5.0, *L.space.bounds["nu"]))}
    prob = IpoptProblem(L, L.space.noise_names, fixed=start, ipopt=ipopt, engine=engine)
    res = prob.solve(L.space.to_box(start)[prob.index])
    full = _natural_from(prob, res["y"], start)
    return float(res["objective"]), {n: full[n] for n in L.space.noise_names}


def fit_channel(channel_data, model: str, kind: str = DEFAULTS["fit"]["likelihood"], *,
                bounds=None, subsample: int | None = DEFAULTS["fit"]["subsample"],
                intermediate: int | None = 50000, seed: int = 0, grid: dict | None = None,
                n_starts: int = N_STARTS, laplace: bool = True,
                ipopt: dict | None = None, engine: str = DEFAULTS["fit"]["engine"]) -> FitResult:
    """Maximum-likelihood fit of one channel (procedure in the module docstring).

    Parameters
    ----------
    channel_data : ChannelData
        One channel's samples (see :class:`~sgdstat.fit.likelihood.Likelihood`).
    model : str
        A registered model (:mod:`sgdstat.models.registry`).
    kind : {"gaussian_cbrt", "student_t_cbrt", "gaussian_log"}
        Likelihood kind (default the schema's ``fit.likelihood``, :mod:`sgdstat.config`).
    bounds : dict, optional
        Bound overrides (:func:`~sgdstat.fit.transforms.parameter_space`).
    subsample : int or None, optional
        Samples of the stratified multi-start subsample (default the schema's
        ``fit.subsample``, 20000; None or >= n: all samples, no polish).
    intermediate : int or None, optional
        Samples of a second stratified subsample on which the best start is polished
        before all samples (default 50000; skipped when None or not between the two).
    seed : int, optional
        Seed of the subsample.
    grid : dict, optional
        Candidate design override (default the model's ``start_grid``).
    n_starts : int, optional
        IPOPT runs from the best ``n_starts`` candidates (:data:`N_STARTS`).
    laplace : bool, optional
        Compute the Laplace covariance and standard errors (default True).
    ipopt : dict, optional
        IPOPT option overrides (e.g. ``{"tol": 1e-12}``).
    engine : {"auto", "compiled", "symbolic"}, optional
        Objective engine (:data:`sgdstat.fit.cbuild.ENGINES`); recorded in ``extra["engine"]``.

    Returns
    -------
    FitResult
        Also when IPOPT did not converge (``success`` False; a
        :class:`FitConvergenceWarning` is issued).

    Raises
    ------
    FitDataError
        For unusable data (message names material and channel).
    """
    from sgdstat.data.reductions import subsample as stratified

    t0, cpu0 = time.perf_counter(), time.process_time()
    space = parameter_space(model, kind, bounds)
    full = Likelihood(channel_data, model, kind, space=space)
    if subsample is not None and subsample < full.n:
        sub = Likelihood(stratified(channel_data, subsample, seed=seed), model, kind, space=space)
    else:
        sub = full
    names = _opt_names(full)
    clock = {"setup": time.process_time() - cpu0}
    starts = start_points(sub, grid)
    n_candidates = len(starts)
    ranked = np.argsort([sub.objective(s) for s in starts], kind="stable")
    starts = [starts[i] for i in ranked[:n_starts]]
    clock["candidates"] = time.process_time() - cpu0 - sum(clock.values())
    prob = IpoptProblem(sub, names, ipopt=ipopt, engine=engine)
    runs = [refine_active(prob, prob.solve(space.to_box(s)[prob.index])) for s in starts]
    objs = np.array([r["objective"] if math.isfinite(r["objective"]) else np.inf for r in runs])
    ib = int(np.argmin(objs))
    best = runs[ib]
    tie = RELATIVE_TIE * max(abs(objs[ib]), 1e-300)
    summary = {
        "n_candidates": n_candidates,
        "n_starts": len(runs),
        "n_success": int(sum(r["success"] for r in runs)),
        "n_within_tol": int(np.sum(np.abs(objs - objs[ib]) <= tie)),
        "tol": RELATIVE_TIE,
        "objectives": objs.tolist(),
        "best_start": {k: float(v) for k, v in starts[ib].items()},
    }
    clock["multistart"] = time.process_time() - cpu0 - sum(clock.values())
    final, final_prob = best, prob
    stages = []
    if sub is not full and intermediate is not None and sub.n < intermediate < full.n:
        mid = Likelihood(stratified(channel_data, intermediate, seed=seed), model, kind,
                         space=space)
        stages.append(mid)
    if sub is not full:
        stages.append(full)
    polish_options = {**POLISH_OPTIONS, **(ipopt or {})}
    for lik in stages:
        final_prob = IpoptProblem(lik, names, ipopt=polish_options, engine=engine)
        final = polish(final_prob, final)
        clock[f"polish_{lik.n}"] = time.process_time() - cpu0 - sum(clock.values())
    nat = _natural_from(final_prob, final["y"], starts[ib])
    y_opt = space.to_box(nat)[final_prob.index]
    objective = final_prob.objective(y_opt)
    w = full.total_weight
    if kind == "student_t_cbrt":
        loglike = -w * objective
    else:
        nat["sigma"] = math.sqrt(max(2.0 * objective, 0.0))
        loglike = (-w * (math.log(nat["sigma"]) + 0.5 * math.log(2 * math.pi) + 0.5)
                   if nat["sigma"] > 0 else math.inf)
    result = FitResult(
        material=str(getattr(channel_data, "material", "") or ""),
        channel=_channel_name(channel_data),
        model=space.model, kind=kind, names=list(space.names), params=nat,
        objective=objective, loglike=loglike, status=final["status"],
        success=final["success"], iterations=final["iterations"], inf_du=final["inf_du"],
        kkt_residual=final["kkt_residual"], wall_time=0.0, n_samples=full.n,
        total_weight=full.total_weight, n_subsample=sub.n, starts=summary,
        active=space.active(nat),
    )
    if laplace:
        from sgdstat.fit.laplace import laplace_approximation, nll_box_derivatives

        deriv = nll_box_derivatives(full, nat, final_prob.gradient(y_opt),
                                    final_prob.hessian(y_opt), objective=objective)
        lap = laplace_approximation(full, nat, box_derivatives=deriv)
        result.z = lap.z.tolist()
        result.covariance = lap.covariance.tolist()
        result.std_errors = dict(zip(space.names, lap.std_errors.tolist(), strict=True))
        result.hessian_pd = lap.positive_definite
        clock["laplace"] = time.process_time() - cpu0 - sum(clock.values())
    result.wall_time = time.perf_counter() - t0
    result.extra["cpu_seconds"] = clock
    result.extra["engine"] = final_prob.engine
    if not result.success:
        warnings.warn(f"{full.label}: IPOPT did not converge ({result.status}); result returned "
                      "with its status", FitConvergenceWarning, stacklevel=2)
    return result


def _channel_name(channel_data) -> str:
    name = getattr(channel_data, "channel_name", None)
    if name is not None:
        return str(name)
    ch = getattr(channel_data, "channel", "")
    return "" if ch is None else str(ch)
