"""Colour-difference comparison of fitted-model renders against the measured-data render.

Every render of a comparison is tone mapped with one exposure (the Reinhard key exposure of
the data render, :func:`sgdstat.render.color.reinhard_exposure`) and one operator, then
converted to CIELAB; the per-pixel CIEDE2000 difference of each model render from the data
render is the heat map (as the "Lab difference" images of Bagher et al. 2012), and its mean
and 95th percentile over the sphere pixels summarise a model.

Statistics are plain functions on arrays (:func:`delta_e_map`, :func:`delta_e_stats`);
the PNG writers (:func:`save_image`, :func:`save_heatmap`) only consume arrays.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Mapping

import numpy as np

from sgdstat.render.color import delta_e_ciede2000, reinhard_exposure, rgb_to_lab, to_display

__all__ = [
    "STATS_COLUMNS",
    "delta_e_map",
    "delta_e_stats",
    "compare_renders",
    "save_image",
    "save_heatmap",
    "write_stats_csv",
]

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
        raise ValueError(f"images must have the same (H, W, 3) shape, got {reference.shape}, {test.shape}")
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


def compare_renders(renders: Mapping[str, np.ndarray], reference: str, mask, *, exposure=None,
                    operator="reinhard"):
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
    maps = {k: delta_e_map(display[reference], v, mask) for k, v in display.items() if k != reference}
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
    cm = plt.get_cmap(cmap).copy()
    cm.set_bad("black")
    fig, ax = plt.subplots(figsize=(4.2, 3.6), dpi=100)
    try:
        im = ax.imshow(np.ma.masked_invalid(d), cmap=cm, vmin=0.0, vmax=vmax, interpolation="nearest")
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
