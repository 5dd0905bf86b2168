"""Export fitted materials for renderers and analysis tools.

Formats (--format, comma-separated; files are named after the fit's material):

  bbm      <material>.fit: the SGD fit and its G1 approximation as a Bagher line of the
           BRDF benchmark bbm (needs an SGD --fit and --g1).
  mitsuba  <material>_<model>.xml: each Beckmann or GGX --fit as a Mitsuba 3 BSDF (an
           approximation: one roughness, constant Fresnel; see docs/outputs.md).
  idata    <material>.idata.nc: the posterior of the three channels as one ArviZ
           InferenceData with observed_data, log_likelihood, posterior_predictive and prior
           (needs --posterior, --data and the posterior model's --fit).

Inputs are workflow outputs: results/fits/<model>/<material>.json, results/g1/<material>/,
results/posterior/<material>/ and the measurement (results/data/<material>.binary).
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from sgdstat.commands import UserError

__all__ = ["NAME", "HELP", "FORMATS", "add_arguments", "run"]

NAME = "export"
HELP = "write fits as bbm .fit lines, Mitsuba 3 BSDFs and one ArviZ InferenceData per material"
FORMATS = ("bbm", "mitsuba", "idata")

_log = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``sgdstat export``."""
    from sgdstat.config import DEFAULTS

    parser.add_argument("--format", default="bbm,mitsuba,idata",
                        help="comma-separated formats among bbm, mitsuba, idata (default all)")
    parser.add_argument("--out", required=True, metavar="DIR", help="output folder (created)")
    parser.add_argument("--fit", action="append", default=[], metavar="FIT.json",
                        help="a fit file of `sgdstat fit` / the workflow (repeat for several "
                             "models)")
    parser.add_argument("--g1", metavar="DIR", help="folder of the G1 refits <channel>.json")
    parser.add_argument("--posterior", metavar="DIR",
                        help="posterior folder with <channel>/idata.nc, chain.h5, "
                             "diagnostics.json")
    parser.add_argument("--data", metavar="FILE.binary", help="the measurement (idata)")
    parser.add_argument("--config", metavar="CONFIG.yaml",
                        help="workflow config whose posterior priors were used (idata; "
                             "default: the default priors)")
    parser.add_argument("--draws", type=int, default=DEFAULTS["export"]["draws"], metavar="N",
                        help="posterior draws per chain kept in the idata file "
                             "(default %(default)s)")
    parser.add_argument("--seed", type=int, default=0,
                        help="seed of the prior and posterior-predictive draws (default 0)")


def _formats(text: str) -> list[str]:
    chosen = [t.strip() for t in text.split(",") if t.strip()]
    unknown = [f for f in chosen if f not in FORMATS]
    if unknown or not chosen:
        raise UserError(f"--format: unknown {','.join(unknown) or 'empty'}; "
                        f"choose from {','.join(FORMATS)}")
    return list(dict.fromkeys(chosen))


def _prior_config(path) -> dict:
    import yaml

    from sgdstat.posterior.sampler import settings_from_config

    if path is None:
        return {}
    try:
        config = yaml.safe_load(Path(path).read_text()) or {}
    except yaml.YAMLError as exc:
        raise UserError(f"{path}: not a YAML file ({' '.join(str(exc).split())})") from None
    if not isinstance(config, dict) or not isinstance(config.get("posterior", {}), dict):
        raise UserError(f"{path}: no posterior section")
    return settings_from_config(config.get("posterior", {}))["prior_config"]


def run(args: argparse.Namespace) -> int:
    """Write the chosen formats; returns 0."""
    from sgdstat.export.files import export_bbm, export_idata, export_mitsuba, read_json
    from sgdstat.export.mitsuba import mitsuba_models

    formats = _formats(args.format)
    if args.draws < 1:
        raise UserError("--draws must be >= 1")
    try:
        fits = {}
        for path in args.fit:
            fits.setdefault(read_json(path, "material", "model")["model"], path)
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        written = []
        if "bbm" in formats:
            if "sgd" not in fits or args.g1 is None:
                raise UserError("--format bbm needs an SGD --fit and --g1")
            written.append(out / f"{read_json(fits['sgd'])['material']}.fit")
            export_bbm(fits["sgd"], args.g1, written[-1])
        if "mitsuba" in formats:
            models = [m for m in mitsuba_models() if m in fits]
            if not models:
                raise UserError("--format mitsuba needs a Beckmann or GGX --fit")
            for model in models:
                written.append(out / f"{read_json(fits[model])['material']}_{model}.xml")
                export_mitsuba(fits[model], written[-1])
        if "idata" in formats:
            if args.posterior is None or args.data is None:
                raise UserError("--format idata needs --posterior and --data")
            model = read_json(Path(args.posterior) / "red" / "diagnostics.json", "model")["model"]
            if model not in fits:
                raise UserError(f"--format idata needs the {model} --fit of the posterior")
            written.append(out / f"{read_json(fits[model])['material']}.idata.nc")
            export_idata(args.data, fits[model], args.posterior, written[-1],
                         prior_config=_prior_config(args.config), draws=args.draws,
                         seed=args.seed)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    for path in written:
        _log.info("wrote %s", path)
    return 0
