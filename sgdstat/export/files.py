"""File-level exports shared by ``sgdstat export`` and the workflow's ``export_*`` rules.

Each function reads workflow outputs (fit files ``results/fits/<model>/<material>.json``,
G1 refits ``results/g1/<material>/<channel>.json``, posterior folders
``results/posterior/<material>/``) and writes one exported file. A bad input raises
``ValueError`` whose message starts with the file's path; a missing file raises
``FileNotFoundError``.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from sgdstat.config import DEFAULTS
from sgdstat.data.reference import CHANNELS
from sgdstat.results import FitFile, read_json

__all__ = ["export_bbm", "export_mitsuba", "export_idata"]


def _in(path, call):
    """Run ``call()``; a ``ValueError`` or ``KeyError`` gets ``path`` in front of its message."""
    try:
        return call()
    except (ValueError, KeyError) as exc:
        message = exc.args[0] if exc.args else type(exc).__name__
        if isinstance(message, str) and message.startswith(str(path)):
            raise
        raise ValueError(f"{path}: {message}") from None


def export_bbm(fit_path, g1_dir, out_path) -> None:
    """Write the bbm ``.fit`` file (one ``Bagher`` line) of an SGD fit and its G1 refits.

    Parameters
    ----------
    fit_path : path-like
        SGD fit file; its ``material`` names the line.
    g1_dir : path-like
        Folder of the G1 refit files ``<channel>.json``.
    out_path : path-like
    """
    from sgdstat import __version__
    from sgdstat.export.bbm import bagher_inputs, bagher_line, write_fit_file

    fit = FitFile.read(fit_path, "material", "model", "channels")
    g1 = {c: read_json(Path(g1_dir) / f"{c}.json", "point") for c in CHANNELS}
    params, points = _in(fit_path, lambda: bagher_inputs(fit, g1))
    line = _in(g1_dir, lambda: bagher_line(fit["material"], params, points))
    write_fit_file(out_path, [line], comment=(
        f"sgdstat {__version__}: maximum-likelihood SGD fit of {fit['material']} "
        f"({fit.get('kind', '?')} likelihood) with the G1 approximation refitted there"))


def export_mitsuba(fit_path, out_path) -> None:
    """Write the Mitsuba 3 scene file of a Beckmann or GGX fit (:mod:`sgdstat.export.mitsuba`)."""
    from sgdstat.export.mitsuba import mitsuba_xml

    fit = FitFile.read(fit_path, "material", "model", "channels")
    channels = {c: fit.params(c) for c in fit.channels}
    text = _in(fit_path, lambda: mitsuba_xml(fit.material, fit.model, channels))
    Path(out_path).write_text(text)


def export_idata(data_path, fit_path, posterior_dir, out_path, *,
                 prior_config: Mapping | None = None, draws: int = DEFAULTS["export"]["draws"],
                 seed: int = 0) -> None:
    """Write the material's InferenceData (:mod:`sgdstat.export.idata`).

    Parameters
    ----------
    data_path : path-like
        The MERL-format measurement the posterior was sampled on.
    fit_path : path-like
        The posterior model's fit file: the material name and the cuts (``data``).
    posterior_dir : path-like
        ``results/posterior/<material>``.
    out_path : path-like
    prior_config, draws, seed
        As for :func:`sgdstat.export.idata.material_inference_data`.
    """
    from sgdstat.data.dataset import Material
    from sgdstat.export.idata import material_inference_data, write_inference_data

    fit = read_json(fit_path, "material", "model", "data")
    for channel in CHANNELS:
        path = Path(posterior_dir) / channel / "diagnostics.json"
        model = read_json(path, "model", "kind", "n_sub")["model"]
        if model != fit["model"]:
            raise ValueError(f"{path}: a {model} posterior, but {fit_path} is a "
                             f"{fit['model']} fit")
    material = Material.from_file(data_path, name=fit["material"])
    groups = _in(posterior_dir, lambda: material_inference_data(
        material, posterior_dir, fit["data"], prior_config=prior_config, draws=draws,
        seed=seed))
    write_inference_data(groups, out_path)
