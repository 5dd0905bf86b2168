"""The result tables of ``results/tables/``: parameters, G1 refit, model comparison and
the comparison with the published SGD table.

Every table is built by a plain function from already-loaded workflow files, so tests
can build them from small in-memory inputs; :func:`load_inputs` reads the files and
:func:`write_table` writes a table as CSV and, next to it, as LaTeX (``.tex``, pandas
``to_latex``). The columns are documented in ``docs/outputs.md``.

Inputs (layouts written by the workflow):

* fit JSON ``results/fits/{model}/{material}.json`` (:func:`sgdstat.pipeline.fit_material`);
* metrics JSON ``results/metrics/{material}.json`` (:func:`sgdstat.evaluate.evaluate_material`);
* posterior ``results/posterior/{material}/{channel}/summary.csv`` (index ``parameter``,
  :data:`sgdstat.posterior.summary.TABLE_COLUMNS`) and ``diagnostics.json``
  (:meth:`sgdstat.posterior.sampler.PosteriorResult.report`); material and channel are
  the two folders above the file;
* G1 JSON ``results/g1/{material}/{channel}.json`` (:func:`sgdstat.g1fit.g1_posterior_refit`);
* render statistics ``results/renders/{material}/delta_e.csv`` (columns ``material, model,
  mean_delta_e, p95_delta_e, n_pixels``).

Intervals are the 95% equal-tailed posterior intervals (``eti95_low``, ``eti95_high``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from sgdstat.data.reference import CHANNELS, SGD_PARAMS
from sgdstat.evaluate import METRIC_NAMES
from sgdstat.results import (
    FitFile,
    as_float,
    material_channel,
    ml_vs_posterior,
    read_diagnostics,
    read_g1,
    read_metrics,
    read_summary,
)

__all__ = [
    "COMPARISON_METRICS",
    "HIGHER_IS_BETTER",
    "G1_TABLE_QUANTITIES",
    "VS_PUBLISHED_COLUMNS",
    "TableInputs",
    "load_inputs",
    "params_table",
    "g1_table",
    "comparison_table",
    "vs_published_table",
    "write_table",
    "build_tables",
]

COMPARISON_METRICS = (*METRIC_NAMES, "loglike", "bic")
"""Per-model columns of :func:`comparison_table` (``<model>_<metric>``)."""

HIGHER_IS_BETTER = frozenset({"loglike"})
"""Metrics where the largest value wins (all others: the smallest)."""

G1_TABLE_QUANTITIES = ("lambda", "c", "k", "theta0", "max_err")
"""Quantities of :func:`g1_table` with ``_median``, ``_lo95``, ``_hi95`` columns."""

VS_PUBLISHED_COLUMNS = (
    "material", "channel", "parameter", "ml", "median", "lo95", "hi95", "published",
    "in_eti95",
    *(f"{who}_{m}" for m in (*METRIC_NAMES, "loglike") for who in ("ours", "published")),
    "paper_error",
)
"""Columns of :func:`vs_published_table` (also of the empty table)."""


@dataclass
class TableInputs:
    """Loaded workflow files (see the module docstring).

    Attributes
    ----------
    fits : dict of (model, material) to sgdstat.results.FitFile
    metrics : dict of material to dict
    summaries : dict of (material, channel) to pandas.DataFrame
    diagnostics : dict of (material, channel) to dict
    g1 : dict of (material, channel) to dict
    renders : pandas.DataFrame or None
        Concatenated render statistics (None when there are none).
    """

    fits: dict = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)
    summaries: dict = field(default_factory=dict)
    diagnostics: dict = field(default_factory=dict)
    g1: dict = field(default_factory=dict)
    renders: pd.DataFrame | None = None


def load_inputs(*, fits: Iterable = (), metrics: Iterable = (), summaries: Iterable = (),
                diagnostics: Iterable = (), g1: Iterable = (),
                renders: Iterable = ()) -> TableInputs:
    """Read the workflow files of the tables.

    Parameters
    ----------
    fits, metrics, summaries, diagnostics, g1, renders : iterables of paths

    Returns
    -------
    TableInputs
    """
    out = TableInputs()
    for path in fits:
        fit = FitFile.read(path)
        out.fits[(fit.model, fit.material)] = fit
    for path in metrics:
        m = read_metrics(path)
        out.metrics[m["material"]] = m
    for path in summaries:
        out.summaries[material_channel(path)] = read_summary(path)
    for path in diagnostics:
        out.diagnostics[material_channel(path)] = read_diagnostics(path)
    for path in g1:
        g = read_g1(path)
        out.g1[(g["material"], g["channel"])] = g
    frames = [pd.read_csv(path) for path in renders]
    out.renders = pd.concat(frames, ignore_index=True) if frames else None
    return out


def _need(mapping, key, what):
    try:
        return mapping[key]
    except KeyError:
        raise KeyError(f"{what} is missing for {key!r}") from None


def _channels(fit: FitFile) -> list[str]:
    return [c for c in CHANNELS if c in fit.channels]


def params_table(model: str, inputs: TableInputs, materials: Iterable[str], *,
                 posterior_model: str = "sgd") -> pd.DataFrame:
    """Maximum-likelihood parameters of one model, one row per material and channel.

    Parameters
    ----------
    model : str
        A registered model (:mod:`sgdstat.models.registry`).
    inputs : TableInputs
        Needs the fits of ``model``, the metrics and, when ``model`` is the posterior
        model, the posterior summaries and diagnostics.
    materials : iterable of str
    posterior_model : str
        The model whose posterior was sampled.

    Returns
    -------
    pandas.DataFrame
        ``material, channel``, the model parameters (ML), its derived quantities at the
        ML point (``ModelSpec.derived``; SGD: ``K = sgd_K(alpha, p)``), ``error``
        (cube-root RMS of the ML fit on the fitted samples), then

        * posterior model: ``<q>_median, <q>_lo95, <q>_hi95`` for every parameter (and
          ``K``) from ``summary.csv``, ``converged`` and ``posterior_reason`` from
          ``diagnostics.json``;
        * other models: ``sigma`` and ``<q>_se`` (Laplace standard errors) for every
          parameter and ``sigma``;

        and ``fit_status``, ``fit_success``, ``hessian_pd``.
    """
    from sgdstat.models.registry import get_model

    spec = get_model(model)
    names = list(spec.param_names)
    posterior = model == posterior_model
    rows = []
    for material in materials:
        fit = FitFile.of(_need(inputs.fits, (model, material), f"the {model} fit"))
        metrics = _need(inputs.metrics, material, "the metrics file")
        for channel in _channels(fit):
            entry = fit.entry(channel)
            params = fit.params(channel)
            row = {"material": material, "channel": channel}
            row.update({n: params[n] for n in names})
            for q, quantity in spec.derived.items():
                row[q] = float(quantity(row))
            quantities = [*names, *spec.derived]
            row["error"] = metrics["channels"][channel]["models"][model]["cbrt_rms"]
            if posterior:
                summary = _need(inputs.summaries, (material, channel), "the posterior summary")
                diag = _need(inputs.diagnostics, (material, channel), "the posterior diagnostics")
                try:
                    joined = ml_vs_posterior(params, summary, quantities)
                except KeyError as exc:
                    raise KeyError(f"material {material!r}, channel {channel}: "
                                   f"{exc.args[0]}") from None
                for q in quantities:
                    row[f"{q}_median"] = joined.loc[q, "median"]
                    row[f"{q}_lo95"] = joined.loc[q, "lo95"]
                    row[f"{q}_hi95"] = joined.loc[q, "hi95"]
                row["converged"] = bool(diag["converged"])
                row["posterior_reason"] = diag["reason"]
            else:
                se = entry.get("std_errors") or {}
                row["sigma"] = params["sigma"]
                for q in [*names, "sigma"]:
                    row[f"{q}_se"] = as_float(se.get(q))
            row["fit_status"] = entry["status"]
            row["fit_success"] = bool(entry["success"])
            row["hessian_pd"] = entry.get("hessian_pd")
            rows.append(row)
    return pd.DataFrame(rows)


def g1_table(inputs: TableInputs, materials: Iterable[str]) -> pd.DataFrame:
    """The G1 approximation per material and channel.

    Returns
    -------
    pandas.DataFrame
        ``material, channel, alpha, p`` (the ML point), ``lambda, c, log10_c, k,
        theta0, max_err, rms_err, status`` of the fit at that point, then
        ``<q>_median, <q>_lo95, <q>_hi95`` over the posterior draws for
        :data:`G1_TABLE_QUANTITIES`, and ``n_draws``.
    """
    rows = []
    for material in materials:
        for channel in CHANNELS:
            g = _need(inputs.g1, (material, channel), "the G1 refit")
            point = g["point"]
            row = {"material": material, "channel": channel}
            for key in ("alpha", "p", "lambda", "c", "log10_c", "k", "theta0", "max_err",
                        "rms_err"):
                row[key] = as_float(point[key])
            row["status"] = point["status"]
            for q in G1_TABLE_QUANTITIES:
                iv = g["intervals"][q]
                row[f"{q}_median"] = as_float(iv["median"])
                row[f"{q}_lo95"] = as_float(iv["lower"])
                row[f"{q}_hi95"] = as_float(iv["upper"])
            row["n_draws"] = int(g["n_draws"])
            rows.append(row)
    return pd.DataFrame(rows)


def _winner(values: Mapping[str, float], metric: str) -> str:
    """Model with the best value, NaN left out (first in order on ties; empty if none).

    An infinite log-likelihood (an exact fit, ``sigma = 0``) wins.
    """
    known = {m: v for m, v in values.items() if not math.isnan(v)}
    if not known:
        return ""
    pick = max if metric in HIGHER_IS_BETTER else min
    return pick(known, key=known.get)


def comparison_table(inputs: TableInputs, materials: Iterable[str],
                     models: Iterable[str]) -> pd.DataFrame:
    """Every model's metrics per material and channel, with the winner per metric.

    Returns
    -------
    pandas.DataFrame
        ``material, channel, n_samples``; ``<model>_<metric>`` for every model and
        metric of :data:`COMPARISON_METRICS`; ``best_<metric>`` (lowest, or highest
        ``loglike``). With render statistics: ``<label>_mean_delta_e`` and
        ``<label>_p95_delta_e`` for every render label of the material (the same on
        its three rows: renders are per material) and ``best_mean_delta_e`` among
        ``models``.
    """
    models = list(models)
    rows = []
    for material in materials:
        metrics = _need(inputs.metrics, material, "the metrics file")
        for channel in CHANNELS:
            ch = metrics["channels"][channel]
            row = {"material": material, "channel": channel, "n_samples": ch["n_samples"]}
            for metric in COMPARISON_METRICS:
                values = {}
                for model in models:
                    if model not in ch["models"]:
                        raise KeyError(f"material {material!r}, channel {channel}: the metrics "
                                       f"file has no model {model!r}")
                    values[model] = as_float(ch["models"][model][metric])
                    row[f"{model}_{metric}"] = values[model]
                row[f"best_{metric}"] = _winner(values, metric)
            rows.append(row)
    table = pd.DataFrame(rows)
    if inputs.renders is None or table.empty:
        return table
    stats = inputs.renders
    labels = list(dict.fromkeys(stats["model"]))
    for label in labels:
        for col in ("mean_delta_e", "p95_delta_e"):
            lookup = stats[stats["model"] == label].set_index("material")[col]
            table[f"{label}_{col}"] = table["material"].map(lookup).astype(float)
    table["best_mean_delta_e"] = [
        _winner({m: row.get(f"{m}_mean_delta_e", math.nan) for m in models}, "mean_delta_e")
        for row in table.to_dict("records")
    ]
    return table


def vs_published_table(inputs: TableInputs, materials: Iterable[str]) -> pd.DataFrame:
    """Our SGD estimates next to the published ones, for published materials.

    Returns
    -------
    pandas.DataFrame
        One row per material, channel and parameter (the six SGD parameters and
        ``K``): ``ml``, ``median``, ``lo95``, ``hi95`` (ours), ``published``,
        ``in_eti95`` (the published value lies in our 95% interval; the published ``K`` is
        the paper's column), and per channel
        (repeated on its rows) ``ours_<metric>`` and ``published_<metric>`` for
        :data:`sgdstat.evaluate.METRIC_NAMES` and ``loglike`` on the same samples, and
        ``paper_error`` (the paper's ``error``, on the paper's data). Empty when no
        material is published.
    """
    from sgdstat.models.registry import get_model

    sgd = get_model("sgd")
    rows = []
    for material in materials:
        metrics = _need(inputs.metrics, material, "the metrics file")
        if not metrics["published"]:
            continue
        fit = FitFile.of(_need(inputs.fits, ("sgd", material), "the sgd fit"))
        for channel in CHANNELS:
            ch = metrics["channels"][channel]
            pub = ch["published"]
            ours = ch["models"]["sgd"]
            summary = _need(inputs.summaries, (material, channel), "the posterior summary")
            joined = ml_vs_posterior(fit.params(channel, SGD_PARAMS), summary,
                                     (*SGD_PARAMS, *sgd.derived))
            published = {**pub["params"], "K": pub["K"]}
            shared = {}
            for metric in (*METRIC_NAMES, "loglike"):
                shared[f"ours_{metric}"] = as_float(ours[metric])
                shared[f"published_{metric}"] = as_float(pub[metric])
            shared["paper_error"] = as_float(pub["paper_error"])
            for name, j in joined.iterrows():
                lo, hi = j["lo95"], j["hi95"]
                value = float(published[name])
                rows.append({
                    "material": material, "channel": channel, "parameter": name,
                    "ml": j["ml"], "median": j["median"],
                    "lo95": lo, "hi95": hi, "published": value,
                    "in_eti95": bool(lo <= value <= hi), **shared,
                })
    return pd.DataFrame(rows, columns=list(VS_PUBLISHED_COLUMNS))


def write_table(table: pd.DataFrame, path) -> tuple[Path, Path]:
    """Write a table as CSV at ``path`` and as LaTeX next to it (``.tex``).

    The LaTeX has no index, four significant digits and ``--`` for missing values.

    Returns
    -------
    csv_path, tex_path : Path
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(path, index=False)
    tex = path.with_suffix(".tex")
    tex.write_text(table.to_latex(index=False, float_format="%.4g", na_rep="--", escape=True))
    return path, tex


def build_tables(inputs: TableInputs, materials: Iterable[str], models: Iterable[str], *,
                 posterior_model: str = "sgd") -> dict:
    """Every table of ``results/tables/``.

    Returns
    -------
    dict of str to pandas.DataFrame
        ``"<model>_params"`` for every model, ``"g1_params"``, ``"model_comparison"``,
        ``"vs_published"``.
    """
    materials, models = list(materials), list(models)
    from sgdstat.models.registry import get_model

    if not get_model(posterior_model).g1_approximation:
        raise ValueError(f"the G1 table needs the posterior of a model with the G1 "
                         f"approximation (SGD); posterior model is {posterior_model!r}")
    out = {f"{m}_params": params_table(m, inputs, materials, posterior_model=posterior_model)
           for m in models}
    out["g1_params"] = g1_table(inputs, materials)
    out["model_comparison"] = comparison_table(inputs, materials, models)
    out["vs_published"] = vs_published_table(inputs, materials)
    return out

