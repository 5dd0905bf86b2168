"""Colour-difference comparison of fitted-model renders against the measured-data render.

Every render of a comparison is tone mapped with one exposure (the Reinhard key exposure of
the data render, :func:`sgdstat.render.color.reinhard_exposure`) and one operator, then
converted to CIELAB; the per-pixel CIEDE2000 difference of each model render from the data
render is the heat map (as the "Lab difference" images of Bagher et al. 2012), and its mean
and 95th percentile over the sphere pixels summarise a model.

Statistics are plain functions on arrays (:func:`delta_e_map`, :func:`delta_e_stats`);
the PNG writers (:func:`save_image`, :func:`save_heatmap`) only consume arrays.
:func:`render_comparison` runs the whole comparison of one material (the measured data
and every fit rendered with the same lighting, resolution, samples and seed) and
:func:`write_comparison` writes its PNGs and CSV; :func:`load_fit` and
:func:`load_posterior_mean` read the workflow's fit JSON and posterior summary CSV files.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from sgdstat.config import DEFAULTS
from sgdstat.models.distributions import get_distribution
from sgdstat.render.analytic import AnalyticBRDF
from sgdstat.render.color import delta_e_ciede2000, reinhard_exposure, rgb_to_lab, to_display
from sgdstat.render.lighting import make_lighting
from sgdstat.render.merl_lookup import MerlTable
from sgdstat.render.proposal import SeedProposal
from sgdstat.render.sphere import render_spheres

__all__ = [
    "CHANNEL_NAMES",
    "DATA_LABEL",
    "STATS_COLUMNS",
    "Comparison",
    "delta_e_map",
    "delta_e_stats",
    "compare_renders",
    "save_image",
    "save_heatmap",
    "write_stats_csv",
    "load_fit",
    "load_posterior_mean",
    "render_comparison",
    "write_comparison",
]

CHANNEL_NAMES = ("red", "green", "blue")
"""Channel keys of the fit JSON files and posterior summaries, in RGB order."""

DATA_LABEL = "data"
"""Label of the measured-data render (the reference of every comparison)."""

STATS_COLUMNS = ("model", "mean_delta_e", "p95_delta_e", "n_pixels")
"""Columns of a Delta E statistics row (see :func:`delta_e_stats`)."""


def delta_e_map(reference, test, mask=None):
    """Per-pixel CIEDE2000 between two sRGB-encoded display images.

    Parameters
    ----------
    reference, test : array_like, shape (H, W, 3)
        sRGB-encoded images in ``[0, 1]`` (see :func:`sgdstat.render.color.to_display`).
    mask : array_like of bool, shape (H, W), optional
        Pixels to compare (default all).

    Returns
    -------
    delta_e : ndarray, shape (H, W)
        CIEDE2000 differences, NaN outside ``mask``.

    Raises
    ------
    ValueError
        If the shapes differ.
    """
    reference = np.asarray(reference, dtype=float)
    test = np.asarray(test, dtype=float)
    if reference.shape != test.shape or reference.shape[-1] != 3:
        raise ValueError(
            f"images must have the same (H, W, 3) shape, got {reference.shape}, {test.shape}"
        )
    de = delta_e_ciede2000(rgb_to_lab(reference), rgb_to_lab(test))
    if mask is None:
        return de
    return np.where(np.asarray(mask, dtype=bool), de, np.nan)


def delta_e_stats(delta_e, model=""):
    """Mean and 95th percentile of a Delta E map over its finite pixels.

    Parameters
    ----------
    delta_e : array_like, any shape
        Per-pixel differences, NaN for pixels to ignore.
    model : str, optional
        Label stored in the row.

    Returns
    -------
    row : dict
        ``model``, ``mean_delta_e``, ``p95_delta_e`` (``numpy.percentile`` with linear
        interpolation) and ``n_pixels`` (number of finite pixels).

    Raises
    ------
    ValueError
        If no pixel is finite.
    """
    v = np.asarray(delta_e, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        raise ValueError("no finite Delta E values")
    return {
        "model": model,
        "mean_delta_e": float(np.mean(v)),
        "p95_delta_e": float(np.percentile(v, 95.0)),
        "n_pixels": int(v.size),
    }


def compare_renders(
    renders: Mapping[str, np.ndarray], reference: str, mask, *, exposure=None, operator="reinhard"
):
    """Tone map a set of linear renders alike and compare each with the reference.

    Parameters
    ----------
    renders : mapping of str to ndarray, shape (H, W, 3)
        Linear RGB renders keyed by label; one of them is the reference.
    reference : str
        Key of the measured-data render.
    mask : array_like of bool, shape (H, W)
        Sphere pixels.
    exposure : float, optional
        Exposure of all images; default :func:`~sgdstat.render.color.reinhard_exposure`
        of the reference over ``mask``.
    operator : {"reinhard", "clip"}, optional
        Tone-mapping operator of all images.

    Returns
    -------
    display : dict of str to ndarray, shape (H, W, 3)
        sRGB-encoded images, every key of ``renders``.
    maps : dict of str to ndarray, shape (H, W)
        CIEDE2000 maps of every key except ``reference`` (NaN off the sphere).
    rows : list of dict
        :func:`delta_e_stats` rows of the keys of ``maps``, in ``renders`` order.
    exposure : float
        The exposure used.

    Raises
    ------
    KeyError
        If ``reference`` is not a key of ``renders``.
    """
    if reference not in renders:
        raise KeyError(f"reference {reference!r} is not among the renders {list(renders)}")
    if exposure is None:
        exposure = reinhard_exposure(renders[reference], mask)
    display = {k: to_display(v, exposure, operator=operator) for k, v in renders.items()}
    maps = {
        k: delta_e_map(display[reference], v, mask) for k, v in display.items() if k != reference
    }
    rows = [delta_e_stats(m, model=k) for k, m in maps.items()]
    return display, maps, rows, float(exposure)


def save_image(srgb, path):
    """Write an sRGB-encoded image (shape (H, W, 3), values in [0, 1]) as an 8-bit PNG."""
    from matplotlib import image as mpimg

    mpimg.imsave(Path(path), np.clip(np.asarray(srgb, dtype=float), 0.0, 1.0))


def save_heatmap(delta_e, path, *, vmax=None, title=None, cmap="jet"):
    """Write a Delta E map as a PNG heat map with a colour bar.

    Parameters
    ----------
    delta_e : array_like, shape (H, W)
        Per-pixel CIEDE2000, NaN off the sphere (drawn black).
    path : str or path-like
        Output PNG.
    vmax : float, optional
        Top of the colour scale (default: the map's 99th percentile, at least 1); pass the
        same value for every model of a material to make the maps comparable.
    title : str, optional
        Axes title.
    cmap : str, optional
        Matplotlib colour map (default ``"jet"``, as in the paper's difference images).
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    d = np.asarray(delta_e, dtype=float)
    if vmax is None:
        finite = d[np.isfinite(d)]
        vmax = max(1.0, float(np.percentile(finite, 99.0))) if finite.size else 1.0
    cm = plt.get_cmap(cmap).with_extremes(bad="black")
    fig, ax = plt.subplots(figsize=(4.2, 3.6), dpi=100)
    try:
        im = ax.imshow(
            np.ma.masked_invalid(d), cmap=cm, vmin=0.0, vmax=vmax, interpolation="nearest"
        )
        ax.set_axis_off()
        if title:
            ax.set_title(title)
        fig.colorbar(im, ax=ax, label="CIEDE2000 $\\Delta E_{00}$")
        fig.savefig(Path(path), bbox_inches="tight")
    finally:
        plt.close(fig)


def write_stats_csv(rows, path, **extra):
    """Write Delta E rows (:func:`delta_e_stats`) as CSV.

    Parameters
    ----------
    rows : sequence of dict
        Rows with the :data:`STATS_COLUMNS` keys.
    path : str or path-like
        Output CSV.
    **extra
        Constant columns prepended to every row (e.g. ``material="chrome"``).
    """
    columns = [*extra, *STATS_COLUMNS]
    with open(Path(path), "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=columns)
        writer.writeheader()
        for row in rows:
            writer.writerow({**extra, **{k: row[k] for k in STATS_COLUMNS}})


def load_fit(path):
    """Per-channel parameters of a maximum-likelihood fit file.

    Parameters
    ----------
    path : str or path-like
        JSON written by the ``fit`` rule (:func:`sgdstat.pipeline.fit_material`):
        ``{"model": ..., "channels": {"red": {"params": {...}}, ...}}``.

    Returns
    -------
    model : str
        The model name.
    params : list of 3 dict
        The model's parameters (:attr:`Distribution.param_names`) of red, green, blue.

    Raises
    ------
    KeyError
        If a channel or parameter is missing.
    """
    from sgdstat.results import FitFile

    fit = FitFile.read(path)
    names = get_distribution(fit.model).param_names
    return fit.model, [fit.params(c, names) for c in CHANNEL_NAMES]


def load_posterior_mean(paths: Sequence, model: str):
    """Posterior-mean parameters from the per-channel posterior summary tables.

    Parameters
    ----------
    paths : sequence of 3 str or path-like
        ``summary.csv`` of the red, green and blue channels
        (:func:`sgdstat.posterior.summary.posterior_table`: index ``parameter``, column
        ``mean``).
    model : str
        Model whose parameters are read.

    Returns
    -------
    params : list of 3 dict
    """
    import pandas as pd

    if len(paths) != 3:
        raise ValueError(f"need 3 summary files (red, green, blue), got {len(paths)}")
    names = get_distribution(model).param_names
    out = []
    for path in paths:
        table = pd.read_csv(Path(path), index_col=0)
        out.append({k: float(table.loc[k, "mean"]) for k in names})
    return out


@dataclass
class Comparison:
    """Renders of one material and their colour differences.

    Attributes
    ----------
    renders : dict of str to ndarray, shape (N, N, 3)
        Linear RGB renders: :data:`DATA_LABEL` first, then one per fit.
    display : dict of str to ndarray, shape (N, N, 3)
        Their sRGB-encoded tone-mapped images (one exposure for all).
    maps : dict of str to ndarray, shape (N, N)
        CIEDE2000 of each fit against the data (NaN off the sphere).
    rows : list of dict
        :func:`delta_e_stats` of each fit.
    exposure : float
        The common exposure.
    mask : ndarray of bool, shape (N, N)
        Sphere pixels.
    """

    renders: dict
    display: dict
    maps: dict
    rows: list
    exposure: float
    mask: np.ndarray


def _proposal_fit(fits, proposal):
    if proposal in fits:
        return fits[proposal]
    for model, params in fits.values():
        if get_distribution(model).name == "sgd":
            return model, params
    return next(iter(fits.values()))


def render_comparison(
    measured,
    fits: Mapping[str, tuple],
    *,
    lighting=DEFAULTS["render"]["lighting"],
    resolution=DEFAULTS["render"]["size"],
    spp=DEFAULTS["render"]["spp"],
    seed=DEFAULTS["render"]["seed"],
    proposal="sgd",
    defensive=0.5,
    operator="reinhard",
    engine=DEFAULTS["render"]["engine"],
):
    """Render the measured data and every fit with the same sampled directions, and
    compare them.

    All renders share one proposal, the data render's (the seed importance sampling of
    the ``proposal`` fit, made defensive), and its samples
    (:func:`sgdstat.render.sphere.render_spheres`): a fit equal to the data renders
    identically, and the Delta E of a fit carries little Monte Carlo noise.

    Parameters
    ----------
    measured : ndarray, shape (3, n_theta_h, n_theta_d, n_phi_d)
        MERL-format BRDF in 1/sr, negative = invalid (:func:`sgdstat.data.merl_io.read_merl`).
    fits : mapping of str to (model, params)
        Label to model name and the three channels' parameter dictionaries, e.g.
        ``{"sgd": load_fit(...), "sgd_posterior_mean": ("sgd", [...]), ...}``.
    lighting : str or lighting object, optional
        ``"sky"``, ``"point"`` (:func:`sgdstat.render.lighting.make_lighting`) or a
        :class:`SkyEnvironment` / :class:`PointLight`.
    resolution, spp, seed : int, optional
        Passed to :func:`sgdstat.render.sphere.render_spheres` (defaults of ``lighting``,
        ``resolution``, ``spp`` and ``seed``: the schema's ``render`` section).
    proposal : str, optional
        Label of the fit whose seed importance sampling drives every render (default
        ``"sgd"``; without it the first SGD fit, else the first fit).
    defensive : float, optional
        Defensive fraction of the shared proposal (see
        :class:`~sgdstat.render.proposal.SeedProposal`; default 0.5).
    operator : {"reinhard", "clip"}, optional
        Tone-mapping operator.
    engine : {"auto", "compiled", "symbolic"}, optional
        Evaluation route of the fits' BRDFs (:class:`~sgdstat.render.analytic.AnalyticBRDF`;
        default: the schema's ``render.engine``).

    Returns
    -------
    Comparison

    Raises
    ------
    ValueError
        If ``fits`` is empty or uses the label :data:`DATA_LABEL`.
    """
    if not fits:
        raise ValueError("need at least one fit to compare with the data")
    if DATA_LABEL in fits:
        raise ValueError(f"{DATA_LABEL!r} is the label of the data render")
    light = make_lighting(lighting) if isinstance(lighting, str) else lighting
    kw = dict(resolution=resolution, spp=spp, seed=seed)
    model, params = _proposal_fit(fits, proposal)
    brdfs = {DATA_LABEL: MerlTable(measured)}
    brdfs.update({label: AnalyticBRDF(m, p, engine=engine) for label, (m, p) in fits.items()})
    renders, mask = render_spheres(
        brdfs, SeedProposal(model, params, defensive=defensive), light, **kw
    )
    display, maps, rows, exposure = compare_renders(renders, DATA_LABEL, mask, operator=operator)
    return Comparison(renders, display, maps, rows, exposure, mask)


def write_comparison(comparison: Comparison, images_dir, stats_csv, *, material=""):
    """Write the PNGs and the Delta E table of a :class:`Comparison`.

    Parameters
    ----------
    comparison : Comparison
    images_dir : str or path-like
        Folder (created) receiving ``<label>.png`` for every render and
        ``<label>_delta_e.png`` heat maps for every fit, all maps on one colour scale (the
        largest 99th percentile of the maps, at least 1).
    stats_csv : str or path-like
        CSV with columns ``material`` and :data:`STATS_COLUMNS`, one row per fit.
    material : str, optional
        Material name for the CSV and the heat-map titles.

    Returns
    -------
    paths : list of Path
        The files written.
    """
    out = Path(images_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for label, img in comparison.display.items():
        paths.append(out / f"{label}.png")
        save_image(img, paths[-1])
    finite = [m[np.isfinite(m)] for m in comparison.maps.values()]
    vmax = max([1.0] + [float(np.percentile(f, 99.0)) for f in finite if f.size])
    for label, de in comparison.maps.items():
        paths.append(out / f"{label}_delta_e.png")
        title = f"{material} {label}".strip()
        save_heatmap(de, paths[-1], vmax=vmax, title=title)
    write_stats_csv(comparison.rows, stats_csv, material=material)
    paths.append(Path(stats_csv))
    return paths
