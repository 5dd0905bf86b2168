"""The tables of the material report: parameters (the ML-vs-posterior join of
:mod:`sgdstat.results.join`), sampler diagnostics, the honest scale, the exactness check
and the model comparison. Plain functions of loaded files, returning DataFrames."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pandas as pd

from sgdstat.evaluate import METRIC_NAMES
from sgdstat.results import as_float, ml_vs_posterior

__all__ = ["run_thresholds", "parameter_table", "diagnostics_table", "scale_table",
           "exactness_table", "metrics_table"]


def _inside(value: float, lo: float, hi: float) -> str:
    """``"yes"``/``"no"``: ``value`` in ``[lo, hi]``; ``""`` when it is not finite."""
    if not np.isfinite(value):
        return ""
    return "yes" if lo <= value <= hi else "no"


def run_thresholds(diagnostics: Mapping) -> tuple[float, float]:
    """The R-hat bound and ESS minimum a run was judged by (``diagnostics.json``'s
    ``diagnostics``); files written before they were recorded get the defaults of
    :class:`~sgdstat.posterior.diagnostics.ConvergenceCriteria`."""
    from sgdstat.posterior.diagnostics import ConvergenceCriteria

    crit = ConvergenceCriteria()
    return (as_float(diagnostics.get("rhat_max", crit.rhat_max)),
            as_float(diagnostics.get("ess_min", crit.ess_min)))


def parameter_table(fit_entry: Mapping, summary: pd.DataFrame, diagnostics: Mapping, *,
                    published: Mapping | None = None) -> pd.DataFrame:
    """One channel's parameters: ML, posterior summary, published value, diagnostics.

    Parameters
    ----------
    fit_entry : mapping
        The channel of the posterior model's fit JSON.
    summary : pandas.DataFrame
        ``summary.csv`` of the channel.
    diagnostics : mapping
        ``diagnostics.json`` of the channel.
    published : mapping, optional
        Published parameter values (rows ``in 95%`` are added).

    Returns
    -------
    pandas.DataFrame
        One row per quantity of ``summary`` (parameters, noise, derived ``K``): ``ML``
        (``K`` from the ML ``alpha, p``), ``median``, ``2.5%``, ``97.5%``, ``sd``,
        ``ML in 95%``; with ``published``: ``published`` and ``in 95%``; then ``n_eff``
        (the honest-scale effective samples of the parameter, ``pinned`` for a parameter
        held on its bound), ``R-hat``, ``ESS bulk``, ``ESS tail``, ``tau`` (steps; empty
        for derived and pinned quantities), and ``ok`` (R-hat and ESS within the
        thresholds met by a converged chain).
    """
    d = diagnostics["diagnostics"]
    rhat_max, ess_min = run_thresholds(d)
    scale = diagnostics.get("scale", {})
    n_eff = scale.get("n_eff_params", {})
    pinned = set(scale.get("pinned", []))
    rows = []
    for name, s in ml_vs_posterior(fit_entry["params"], summary).iterrows():
        row = {"parameter": name, "ML": s["ml"], "median": s["median"], "2.5%": s["lo95"],
               "97.5%": s["hi95"], "sd": s["sd"], "ML in 95%": _inside(s["ml"], s["lo95"],
                                                                     s["hi95"])}
        if published is not None:
            value = as_float(published.get(name))
            row["published"] = value
            row["in 95%"] = _inside(value, s["lo95"], s["hi95"])
        row["n_eff"] = "pinned" if name in pinned else as_float(n_eff.get(name))
        rhat = as_float(d["rhat"].get(name))
        bulk, tail = as_float(d["ess_bulk"].get(name)), as_float(d["ess_tail"].get(name))
        row.update({"R-hat": rhat, "ESS bulk": bulk, "ESS tail": tail,
                    "tau": as_float(d["tau"].get(name))})
        row["ok"] = not (rhat >= rhat_max or bulk <= ess_min or tail <= ess_min)
        rows.append(row)
    return pd.DataFrame(rows)


def diagnostics_table(diagnostics: Mapping[str, Mapping]) -> pd.DataFrame:
    """Sampler diagnostics, one row per channel.

    Returns
    -------
    pandas.DataFrame
        ``channel, converged, steps, walkers, burn, thin, acceptance, max R-hat,
        min ESS bulk, min ESS tail, max tau, steps / max tau, reason``.
    """
    rows = []
    for channel, rep in diagnostics.items():
        d = rep["diagnostics"]
        tau_max = max(d["tau"].values())
        rows.append({
            "channel": channel, "converged": bool(rep["converged"]), "steps": d["nsteps"],
            "walkers": d["nwalkers"], "burn": d["burn"], "thin": d["thin"],
            "acceptance": float(d["acceptance_mean"]), "max R-hat": max(d["rhat"].values()),
            "min ESS bulk": min(d["ess_bulk"].values()),
            "min ESS tail": min(d["ess_tail"].values()), "max tau": tau_max,
            "steps / max tau": d["nsteps"] / tau_max, "reason": rep["reason"],
        })
    return pd.DataFrame(rows)


def scale_table(diagnostics: Mapping[str, Mapping]) -> pd.DataFrame:
    """The honest scale of each channel.

    Returns
    -------
    pandas.DataFrame
        ``channel, method, n, n_eff, n_eff low, n_eff high, pinned, nugget`` and the
        misfit correlation lengths ``L theta_h, L theta_d, L phi_d`` (bins), ``n_sub``
        (samples of the accepted run's subsample) and ``runs``.
    """
    rows = []
    for channel, rep in diagnostics.items():
        sc = rep["scale"]
        misfit = sc.get("misfit") or {}
        lengths = misfit.get("lengths") or [np.nan] * 3
        low, high = sc.get("n_eff_range", [np.nan, np.nan])
        rows.append({"channel": channel, "method": sc["method"], "n": sc["n"],
                     "n_eff": sc["n_eff"], "n_eff low": low, "n_eff high": high,
                     "pinned": ", ".join(sc.get("pinned", [])) or "-",
                     "nugget": as_float(misfit.get("nugget")), "L theta_h": lengths[0],
                     "L theta_d": lengths[1], "L phi_d": lengths[2], "n_sub": rep["n_sub"],
                     "runs": rep.get("attempts", 1)})
    return pd.DataFrame(rows)


def exactness_table(diagnostics: Mapping[str, Mapping]) -> pd.DataFrame:
    """The exactness check of each channel (:mod:`sgdstat.posterior.exactness`).

    Returns
    -------
    pandas.DataFrame
        ``channel, draws, sd (nats), max deviation (nats), ESS fraction, ML gap,
        median gap, Gaussian median gap, exact`` (``exact`` False flags the row).
    """
    rows = []
    for channel, rep in diagnostics.items():
        ex = rep.get("exactness") or {}
        rows.append({"channel": channel, "draws": ex.get("ndraws"),
                     "sd (nats)": as_float(ex.get("sd")),
                     "max deviation (nats)": as_float(ex.get("max_dev")),
                     "ESS fraction": as_float(ex.get("ess_fraction")),
                     "ML gap": as_float(ex.get("ml_gap")),
                     "median gap": as_float(ex.get("gap_median")),
                     "Gaussian median gap": as_float(ex.get("gap_expected")),
                     "exact": bool(ex.get("passed", False))})
    return pd.DataFrame(rows)


def metrics_table(metrics: Mapping) -> pd.DataFrame:
    """Metrics of every model (and of the published SGD), one row per channel and model.

    Returns
    -------
    pandas.DataFrame
        ``channel, model``, :data:`sgdstat.evaluate.METRIC_NAMES`, ``loglike``,
        ``n_params``, ``bic``, ``fit status``; the published SGD appears as model
        ``published sgd`` (status ``not fitted``).
    """
    rows = []
    for channel, ch in metrics["channels"].items():
        entries = dict(ch["models"])
        if ch.get("published"):
            entries["published sgd"] = {**ch["published"], "status": "not fitted"}
        for model, m in entries.items():
            row = {"channel": channel, "model": model}
            row.update({k: as_float(m[k]) for k in (*METRIC_NAMES, "loglike", "bic")})
            row["n_params"] = m["n_params"]
            row["fit status"] = m["status"]
            rows.append(row)
    return pd.DataFrame(rows)

