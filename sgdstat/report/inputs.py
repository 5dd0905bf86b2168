"""The workflow files of one material's report, loaded (:class:`MaterialInputs`)."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from sgdstat.data.reference import CHANNELS
from sgdstat.results import FitFile, read_diagnostics, read_g1, read_metrics, read_summary

__all__ = ["MaterialInputs", "load_material_inputs"]


@dataclass
class MaterialInputs:
    """The workflow files of one material, loaded.

    Attributes
    ----------
    material : sgdstat.data.dataset.Material
    fits : dict of str to sgdstat.results.FitFile
        Model name to fit file.
    summaries : dict of str to pandas.DataFrame
        Channel to posterior ``summary.csv`` (index ``parameter``).
    diagnostics : dict of str to dict
        Channel to ``diagnostics.json``.
    posteriors : dict of str to xarray.Dataset
        Channel to the ``posterior`` group of ``idata.nc`` (draws ``(chain, draw)``).
    g1 : dict of str to dict
        Channel to the G1 refit JSON.
    metrics : dict
        The metrics JSON.
    render_stats : pandas.DataFrame or None
        ``delta_e.csv`` rows of the material.
    render_images : Path or None
        Folder of the render PNGs.
    """

    material: object
    fits: dict
    summaries: dict
    diagnostics: dict
    posteriors: dict
    g1: dict
    metrics: dict
    render_stats: pd.DataFrame | None = None
    render_images: Path | None = None


def _by_channel(paths, what: str, material: str) -> dict:
    """Channel name of each ``.../<channel>/<file>`` or ``.../<channel>.json`` path."""
    out = {}
    for path in paths:
        path = Path(path)
        channel = path.stem if path.stem in CHANNELS else path.parent.name
        if channel not in CHANNELS:
            raise ValueError(f"material {material!r}: cannot tell the channel of {what} {path}")
        out[channel] = path
    missing = [c for c in CHANNELS if c not in out]
    if missing:
        raise ValueError(f"material {material!r}: no {what} for channels {missing}")
    return out


def load_material_inputs(data, *, fits: Iterable, idata: Iterable, summaries: Iterable,
                         diagnostics: Iterable, g1: Iterable, metrics, renders: Iterable = (),
                         render_images=None, name: str | None = None) -> MaterialInputs:
    """Read the files of one material's report.

    Parameters
    ----------
    data : path
        The MERL-format measurement.
    fits : iterable of paths
        Fit JSON per model.
    idata, summaries, diagnostics : iterables of paths
        ``results/posterior/{material}/{channel}/...`` per channel.
    g1 : iterable of paths
        ``results/g1/{material}/{channel}.json`` per channel.
    metrics : path
    renders : iterable of paths
        ``delta_e.csv`` (zero or one).
    render_images : path, optional
        The render images folder.
    name : str, optional
        Material name (default the data file stem).

    Returns
    -------
    MaterialInputs
    """
    from sgdstat.data.dataset import Material
    from sgdstat.posterior.summary import read_posterior

    material = Material.from_file(data, name=name)
    fit_map = {}
    for path in fits:
        fit = FitFile.read(path)
        fit_map[fit.model] = fit
    posteriors = {}
    for channel, path in _by_channel(idata, "idata.nc", material.name).items():
        posteriors[channel] = read_posterior(path)
    renders = list(renders)
    return MaterialInputs(
        material=material,
        fits=fit_map,
        summaries={c: read_summary(p)
                   for c, p in _by_channel(summaries, "summary.csv", material.name).items()},
        diagnostics={c: read_diagnostics(p)
                     for c, p in _by_channel(diagnostics, "diagnostics.json",
                                             material.name).items()},
        posteriors=posteriors,
        g1={c: read_g1(p) for c, p in _by_channel(g1, "G1 refit", material.name).items()},
        metrics=read_metrics(metrics),
        render_stats=pd.concat([pd.read_csv(p) for p in renders]) if renders else None,
        render_images=None if render_images is None else Path(render_images),
    )

