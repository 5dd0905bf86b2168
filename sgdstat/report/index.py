"""The index page (``results/index.html``): a figure of every model's error across the
materials, then one row per material with its data and fit sphere thumbnails, summary
numbers and a link to the material's report.

Rows come from two tables of ``results/tables/`` (:mod:`sgdstat.tables`):
``sgd_params.csv`` (``converged``, ``posterior_reason``) and ``model_comparison.csv``
(``<model>_cbrt_rms``, ``best_cbrt_rms``, ``best_bic`` and, with renders,
``<model>_mean_delta_e``, ``best_mean_delta_e``). Thumbnails are downscaled copies of the
render rule's PNGs (``results/renders/{material}/images/<label>.png``), written next to
the index and loaded lazily, so the page stays light with many materials.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np
import pandas as pd

from sgdstat.data.reference import CHANNELS
from sgdstat.render.compare import save_image
from sgdstat.report import figures
from sgdstat.report.html import escape, figure, page, paragraph, table

__all__ = [
    "THUMBNAIL_SIZE",
    "channel_rows",
    "index_rows",
    "summary_figure",
    "write_thumbnail",
    "write_thumbnails",
    "interval_sentence",
    "index_page",
]

THUMBNAIL_SIZE = 64
"""Largest side of a thumbnail, pixels (also its displayed size)."""


def channel_rows(sgd: pd.DataFrame, comparison: pd.DataFrame,
                 models: Iterable[str]) -> pd.DataFrame:
    """The two tables joined, one row per material and channel, in ``sgd`` order.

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
        ``material, channel, converged`` (bool), ``posterior_reason``,
        ``<model>_cbrt_rms``, ``best_cbrt_rms``, ``best_bic`` and, when the comparison has
        render columns, ``<model>_mean_delta_e`` and ``best_mean_delta_e``.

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
    columns = [f"{m}_cbrt_rms" for m in models] + ["best_cbrt_rms", "best_bic"]
    if "best_mean_delta_e" in comparison:
        columns += [f"{m}_mean_delta_e" for m in models] + ["best_mean_delta_e"]
    out = left.merge(comparison[[*keys, *columns]], on=keys, how="left",
                     validate="one_to_one")
    out["converged"] = out["converged"].astype(bool)
    return out


def _winners(values) -> str:
    """The best model of each channel: one name when they agree, else ``red: a, ...``."""
    values = list(values)
    if len(set(values)) == 1:
        return str(values[0])
    return ", ".join(f"{c}: {v}" for c, v in zip(CHANNELS, values, strict=True))


def index_rows(sgd: pd.DataFrame, comparison: pd.DataFrame, models: Iterable[str]) -> pd.DataFrame:
    """The summary rows of the index, one per material, in the order of ``sgd``.

    Parameters
    ----------
    sgd, comparison : pandas.DataFrame
        ``sgd_params.csv`` and ``model_comparison.csv`` (see :func:`channel_rows`).
    models : iterable of str

    Returns
    -------
    pandas.DataFrame
        ``material``, ``converged`` (every channel's posterior converged), ``<model>
        cbrt_rms`` (mean over the channels) per model, ``best cbrt_rms`` and ``best BIC``
        (the winning model of each channel, :func:`_winners`), ``<model> mean ΔE`` per
        model and ``best ΔE`` when the comparison has render columns (renders are per
        material), and ``note`` (``channel: reason`` of every channel not converged).
    """
    models = list(models)
    channels = channel_rows(sgd, comparison, models)
    rows = []
    for material, group in channels.groupby("material", sort=False):
        row = {"material": material, "converged": bool(group["converged"].all())}
        for m in models:
            row[f"{m} cbrt_rms"] = group[f"{m}_cbrt_rms"].mean()
        row["best cbrt_rms"] = _winners(group["best_cbrt_rms"])
        row["best BIC"] = _winners(group["best_bic"])
        if "best_mean_delta_e" in group:
            first = group.iloc[0]
            for m in models:
                row[f"{m} mean ΔE"] = first[f"{m}_mean_delta_e"]
            row["best ΔE"] = first["best_mean_delta_e"]
        row["note"] = "; ".join(f"{c}: {r}" for c, r, ok in zip(
            group["channel"], group["posterior_reason"], group["converged"], strict=True)
            if not ok)
        rows.append(row)
    return pd.DataFrame(rows)


def summary_figure(sgd: pd.DataFrame, comparison: pd.DataFrame, models: Iterable[str]):
    """:func:`sgdstat.report.figures.model_errors` of every material and channel, the
    materials sorted by their mean SGD error (the first model's without SGD).

    Returns
    -------
    matplotlib.figure.Figure
    """
    models = list(models)
    channels = channel_rows(sgd, comparison, models)
    wide = channels.pivot(index="material", columns="channel")
    order = wide[f"{'sgd' if 'sgd' in models else models[0]}_cbrt_rms"].mean(axis=1)
    wide = wide.loc[order.sort_values(kind="stable").index]
    errors = {m: wide[f"{m}_cbrt_rms"][list(CHANNELS)].to_numpy(float) for m in models}
    converged = wide["converged"][list(CHANNELS)].to_numpy(bool)
    return figures.model_errors(list(wide.index), errors, converged)


def write_thumbnail(src, dst, *, size: int = THUMBNAIL_SIZE) -> Path:
    """Write a copy of the PNG ``src`` shrunk by an integer factor (box average) to at
    most ``size`` pixels a side (never enlarged) as ``dst``; return ``dst``."""
    from matplotlib import image as mpimg

    img = np.asarray(mpimg.imread(Path(src)), dtype=float)[..., :3]
    k = max(1, -(-max(img.shape[:2]) // size))
    h, w = (img.shape[0] // k) * k, (img.shape[1] // k) * k
    small = img[:h, :w].reshape(h // k, k, w // k, k, 3).mean(axis=(1, 3))
    save_image(small, dst)
    return Path(dst)


def write_thumbnails(images: Mapping[str, str | os.PathLike], labels: Iterable[str],
                     folder) -> dict[str, dict[str, Path]]:
    """Thumbnails ``<folder>/<material>-<label>.png`` of ``<images[material]>/<label>.png``.

    Parameters
    ----------
    images : mapping of str to path
        Material to its render images folder.
    labels : iterable of str
        Render labels to copy (``data``, a model name, ...).
    folder : path
        Where the thumbnails go (created).

    Returns
    -------
    dict of str to dict of str to Path
        Material to label to thumbnail, the ``thumbnails`` argument of :func:`index_page`.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    labels = list(labels)
    return {material: {label: write_thumbnail(Path(src) / f"{label}.png",
                                              folder / f"{material}-{label}.png")
                       for label in labels}
            for material, src in images.items()}


def _link(path, base) -> str:
    return os.path.relpath(Path(path), Path(base)).replace(os.sep, "/")


def interval_sentence(vs_published: pd.DataFrame) -> str:
    """How often the published parameters lie in the posterior's 95% interval.

    Parameters
    ----------
    vs_published : pandas.DataFrame
        ``vs_published.csv`` (columns ``parameter``, ``in_eti95``).

    Returns
    -------
    str
        ``"... in X of N rows (P%); per parameter: ..."``.
    """
    inside = vs_published["in_eti95"].astype(bool)
    per = inside.groupby(vs_published["parameter"], sort=False).mean()
    return (f"The published parameters (for synthetic data, the truth) lie inside the "
            f"posterior's 95% equal-tailed interval in {int(inside.sum())} of {len(inside)} "
            f"rows ({inside.mean():.0%}); per parameter: "
            + ", ".join(f"{name} {frac:.0%}" for name, frac in per.items()) + ".")


def index_page(sgd: pd.DataFrame, comparison: pd.DataFrame, reports: Mapping[str, str],
               models: Iterable[str], *, base=".",
               thumbnails: Mapping[str, Mapping[str, str | os.PathLike]] | None = None,
               vs_published: pd.DataFrame | None = None) -> str:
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
    thumbnails : mapping of str to mapping of str to path, optional
        Material to render label to thumbnail file (:func:`write_thumbnails`); each label
        becomes a column of lazily loaded images. None: no thumbnail columns.
    vs_published : pandas.DataFrame, optional
        ``vs_published.csv``: the page states how often the published parameters lie in
        the 95% intervals (:func:`interval_sentence`).

    Returns
    -------
    str

    Raises
    ------
    ValueError
        If a material of the tables has no report, or has no thumbnail of a label that
        another material has.
    """
    models = list(models)
    rows = index_rows(sgd, comparison, models)
    missing = sorted(set(rows["material"]) - set(reports))
    if missing:
        raise ValueError(f"no report for materials {missing}")
    thumbnails = thumbnails or {}
    labels = list(dict.fromkeys(label for t in thumbnails.values() for label in t))
    lacking = sorted(m for m in rows["material"] if set(thumbnails.get(m, {})) != set(labels))
    if labels and lacking:
        raise ValueError(f"no thumbnails {labels} for materials {lacking}")
    links = {m: _link(p, base) for m, p in reports.items()}
    for pos, label in enumerate(labels, start=1):
        rows.insert(pos, label, [
            f'<img class="thumb" src="{escape(_link(thumbnails[m][label], base))}" loading="lazy" '
            f'width="{THUMBNAIL_SIZE}" height="{THUMBNAIL_SIZE}" alt="{escape(m)}: {label}">'
            for m in rows["material"]])
    rows.insert(0, "report", [f'<a href="{escape(links[m])}">{escape(m)}</a>'
                              for m in rows["material"]])
    n_mat = len(rows)
    n_bad = int((~channel_rows(sgd, comparison, models)["converged"]).sum())
    intro = paragraph(
        f"{n_mat} material{'s' if n_mat != 1 else ''}, {len(sgd)} channels; "
        + (f"{n_bad} posterior channel{'s' if n_bad != 1 else ''} not converged (red rows)."
           if n_bad else "every posterior channel converged."),
        cls="flag" if n_bad else "ok")
    if vs_published is not None and len(vs_published):
        intro += paragraph(interval_sentence(vs_published))
    caption = ("Cube-root RMS error of the maximum-likelihood fit of each model per "
               "material (lines: mean over the channels; log scale), materials sorted by "
               "their SGD error. Dots: SGD's channels whose posterior converged; red "
               "crosses: channels that did not.")
    legend = paragraph(
        (f"{', '.join(labels)}: sphere renders (full size in the material's report). "
         if labels else "")
        + "cbrt_rms: mean over the channels of the RMS of cbrt(data) - cbrt(model) of the "
        "maximum-likelihood fit on the fitted samples (sr^-1/3; the tables' error "
        "column). best: the model with the lowest value per channel (BIC: lowest BIC). "
        "ΔE: mean CIEDE2000 of the sphere render against the data render. Red rows: a "
        "posterior channel did not converge (note: its reason). Tables: "
        "results/tables/; column meanings: docs/outputs.md.")
    sections = [
        ("Error per material", [figure(summary_figure(sgd, comparison, models), caption)]),
        ("Materials", [legend, table(rows.drop(columns="material"), flag_column="converged",
                                     raw_columns=("report", *labels))]),
    ]
    return page("sgdstat results", sections, intro=intro, toc=False)
