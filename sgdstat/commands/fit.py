"""Fit a Cook-Torrance model (SGD, Beckmann or GGX) to each channel of a MERL .binary file.

Maximum likelihood with IPOPT (sgdstat.fit.fit_channel): multi-start on a stratified
subsample, polish on all samples inside the grazing cut, Laplace standard errors. Writes
JSON with, per channel, the parameters, objective, log-likelihood, solver status,
standard errors and covariance. When the file stem is a material of the published table
(Bagher et al. 2012), each channel also gets objective_at_published: the same objective
at the published SGD parameters (noise parameters profiled), so a fit that is at least
as good has objective <= objective_at_published.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from sgdstat.commands import UserError
from sgdstat.config import DEFAULTS

__all__ = ["NAME", "HELP", "add_arguments", "parse_channels", "fit_file", "run"]

NAME = "fit"
HELP = "maximum-likelihood fit of SGD/Beckmann/GGX to a MERL file, per channel"

_log = logging.getLogger(__name__)

_ALIASES = {"r": 0, "red": 0, "0": 0, "g": 1, "green": 1, "1": 1, "b": 2, "blue": 2, "2": 2}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``sgdstat fit``."""
    from sgdstat.fit.cbuild import ENGINES
    from sgdstat.fit.likelihood import KINDS
    from sgdstat.models.registry import names

    fit, data = DEFAULTS["fit"], DEFAULTS["data"]

    parser.add_argument("file", metavar="FILE.binary", help="MERL file to fit")
    parser.add_argument("--model", required=True, choices=names())
    parser.add_argument("--out", required=True, metavar="FIT.json", help="output JSON file")
    parser.add_argument("--channels", default="r,g,b",
                        help="comma-separated channels: r,g,b / red,green,blue / 0,1,2")
    parser.add_argument("--likelihood", default=fit["likelihood"], choices=KINDS,
                        help="likelihood kind (default %(default)s, see docs/likelihood.md)")
    parser.add_argument("--subsample", type=int, default=fit["subsample"], metavar="N",
                        help="samples of the multi-start subsample (default %(default)s; 0: all)")
    parser.add_argument("--seed", type=int, default=0, help="subsample seed (default 0)")
    parser.add_argument("--grazing-cut", type=float, default=data["grazing_cut_deg"],
                        metavar="DEG",
                        help="keep theta_i, theta_o below DEG degrees (default %(default)g)")
    parser.add_argument("--no-laplace", action="store_true",
                        help="skip the Laplace covariance and standard errors")
    parser.add_argument("--engine", default=fit["engine"], choices=ENGINES,
                        help="objective engine: compiled C kernel (needs gcc or $CC), symbolic "
                             "CasADi expression (no compiler), or auto (compiled when a "
                             "compiler works); default %(default)s")


def parse_channels(text: str) -> list[int]:
    """Channel numbers from ``"r,g,b"``-style text, in the given order, without repeats.

    Raises
    ------
    UserError
        For an unknown channel name or an empty list.
    """
    out = []
    for item in (t.strip().lower() for t in text.split(",")):
        if item not in _ALIASES:
            raise UserError(f"unknown channel {item!r}; use r,g,b, red,green,blue or 0,1,2")
        if _ALIASES[item] not in out:
            out.append(_ALIASES[item])
    if not out:
        raise UserError("no channel given")
    return out


def fit_file(path, model: str, *, channels=(0, 1, 2), kind: str = DEFAULTS["fit"]["likelihood"],
             subsample: int | None = DEFAULTS["fit"]["subsample"], seed: int = 0,
             grazing_cut_deg: float = DEFAULTS["data"]["grazing_cut_deg"], laplace: bool = True,
             engine: str = DEFAULTS["fit"]["engine"]) -> dict:
    """Fit the channels of one MERL file.

    Parameters
    ----------
    path : path-like
        MERL ``.binary`` file; its stem names the material.
    model, kind : str
        Model and likelihood kind.
    channels : sequence of int
    subsample, seed, grazing_cut_deg, laplace, engine
        As for :func:`sgdstat.fit.fit_channel` and :meth:`sgdstat.data.dataset.Material.channel`
        (defaults: the schema's, :data:`sgdstat.config.DEFAULTS`).

    Returns
    -------
    dict
        ``{"file", **sgdstat.pipeline.fit_material(...)}``: ``material``, ``model``,
        ``kind``, ``data`` (the cuts), ``channels``: {name: FitResult.to_dict() +
        objective_at_published (when published)}.
    """
    from sgdstat.data.dataset import Material
    from sgdstat.data.reference import CHANNELS
    from sgdstat.pipeline import fit_material

    result = fit_material(
        Material.from_file(path), model, data={"grazing_cut_deg": grazing_cut_deg},
        kind=kind, subsample=subsample or 0, seed=seed,
        channels=[CHANNELS[c] for c in channels], laplace=laplace, engine=engine,
    )
    return {"file": str(path), **result}


def run(args: argparse.Namespace) -> int:
    """Run ``sgdstat fit``; returns 0 (an unconverged channel is reported, not an error)."""
    from sgdstat.results import to_jsonable, write_json

    if args.subsample is not None and args.subsample < 0:
        raise UserError("--subsample must be >= 0")
    result = fit_file(
        args.file, args.model, channels=parse_channels(args.channels), kind=args.likelihood,
        subsample=args.subsample, seed=args.seed, grazing_cut_deg=args.grazing_cut,
        laplace=not args.no_laplace, engine=args.engine)
    out = Path(args.out)
    write_json(to_jsonable(result), out)
    _log.info("wrote %s", out)
    return 0
