"""The index page (``results/index.html``): every material and channel with its summary
numbers and a link to the material's report.

Rows come from two tables of ``results/tables/`` (:mod:`sgdstat.tables`):
``sgd_params.csv`` (``converged``, ``posterior_reason``, ``error``) and
``model_comparison.csv`` (``<model>_cbrt_rms``, ``best_cbrt_rms``, ``best_bic`` and,
with renders, ``<model>_mean_delta_e``).
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping
from pathlib import Path

import pandas as pd

from sgdstat.report.html import escape, page, paragraph, table

__all__ = ["index_rows", "index_page"]


def index_rows(sgd: pd.DataFrame, comparison: pd.DataFrame, models: Iterable[str]) -> pd.DataFrame:
    """The summary rows of the index, one per material and channel.

    Parameters
    ----------
    sgd : pandas.DataFrame
        ``sgd_params.csv``.
    comparison : pandas.DataFrame
        ``model_comparison.csv``.
    models : iterable of str

    Returns
    -------
    pandas.DataFrame
        ``material, channel, converged, <model> cbrt_rms`` per model, ``best cbrt_rms``,
        ``best BIC``, ``<model> mean ΔE`` per model (when the comparison has render
        columns), ``best ΔE`` (idem) and ``note`` (the posterior's reason when not
        converged).

    Raises
    ------
    ValueError
        If the two tables do not hold the same material and channel rows.
    """
    models = list(models)
    keys = ["material", "channel"]
    left = sgd[[*keys, "converged", "posterior_reason"]]
    ours, theirs = set(left[keys].itertuples(index=False)), set(
        comparison[keys].itertuples(index=False))
    if ours != theirs:
        pairs = ", ".join(f"{m}/{c}" for m, c in sorted(ours ^ theirs))
        raise ValueError(f"sgd_params and model_comparison disagree on rows: {pairs}")
    merged = left.merge(comparison, on=keys, how="left", validate="one_to_one")
    out = merged[keys].copy()
    out["converged"] = merged["converged"].astype(bool)
    for m in models:
        out[f"{m} cbrt_rms"] = merged[f"{m}_cbrt_rms"]
    out["best cbrt_rms"] = merged["best_cbrt_rms"]
    out["best BIC"] = merged["best_bic"]
    if "best_mean_delta_e" in merged:
        for m in models:
            out[f"{m} mean ΔE"] = merged[f"{m}_mean_delta_e"]
        out["best ΔE"] = merged["best_mean_delta_e"]
    out["note"] = [("" if ok else reason) for ok, reason in
                   zip(out["converged"], merged["posterior_reason"], strict=True)]
    return out


def index_page(sgd: pd.DataFrame, comparison: pd.DataFrame, reports: Mapping[str, str],
               models: Iterable[str], *, base=".") -> str:
    """The HTML of the index page.

    Parameters
    ----------
    sgd, comparison : pandas.DataFrame
        ``sgd_params.csv`` and ``model_comparison.csv``.
    reports : mapping of str to path
        Material to its report file; links are relative to ``base``.
    models : iterable of str
    base : path
        Folder of the index page.

    Returns
    -------
    str

    Raises
    ------
    ValueError
        If a material of the tables has no report.
    """
    models = list(models)
    rows = index_rows(sgd, comparison, models)
    missing = sorted(set(rows["material"]) - set(reports))
    if missing:
        raise ValueError(f"no report for materials {missing}")
    links = {m: os.path.relpath(Path(p), Path(base)).replace(os.sep, "/")
             for m, p in reports.items()}
    rows.insert(0, "report", [f'<a href="{escape(links[m])}">{escape(m)}</a>'
                              for m in rows["material"]])
    rows = rows.drop(columns="material")
    n_bad = int((~rows["converged"]).sum())
    n_mat = len(reports)
    intro = paragraph(
        f"{n_mat} material{'s' if n_mat != 1 else ''}, {len(rows)} channels; "
        + (f"{n_bad} posterior channel{'s' if n_bad != 1 else ''} not converged (red rows)."
           if n_bad else "every posterior channel converged."),
        cls="flag" if n_bad else "ok")
    legend = paragraph(
        "cbrt_rms: RMS of cbrt(data) - cbrt(model) of the maximum-likelihood fit on the "
        "fitted samples (sr^-1/3; the tables' error column for SGD). best: the model "
        "with the lowest value (BIC: lowest BIC). ΔE: mean CIEDE2000 of the sphere render "
        "against the data render. Tables: results/tables/; column meanings: "
        "docs/outputs.md.")
    sections = [("Materials", [legend, table(rows, flag_column="converged",
                                             raw_columns=("report",))])]
    return page("sgdstat results", sections, intro=intro, toc=False)
