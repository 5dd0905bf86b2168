"""Sample the posterior of a fitted MERL file, channel by channel (the workflow's builder).

Reads the ``sgdstat fit`` JSON of the file and runs
:func:`sgdstat.posterior.sampler.sample_posterior` on each of its channels: the honest
scale, the subsample and its control variate, the start, the sampler, the exactness
check against the full data. Writes, per channel, ``<out>/<channel>/summary.csv``,
``diagnostics.json``, ``idata.nc`` and ``chain.h5`` (resumed when it exists), the files of
the workflow's ``posterior`` rule.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from sgdstat.commands import UserError

__all__ = ["NAME", "HELP", "add_arguments", "run"]

_log = logging.getLogger(__name__)

NAME = "sample"
HELP = "posterior of a fitted MERL file per channel (honest scale, exactness check)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``sgdstat sample``."""
    from sgdstat.config import DEFAULTS
    from sgdstat.posterior.scale import METHODS

    posterior = DEFAULTS["posterior"]

    parser.add_argument("file", metavar="FILE.binary", help="MERL file")
    parser.add_argument("--fit", required=True, metavar="FIT.json",
                        help="its fit (sgdstat fit; the fit's model and cuts are used)")
    parser.add_argument("--out", required=True, metavar="DIR", help="output folder")
    parser.add_argument("--channels", default=None,
                        help="comma-separated channels (default: every channel of the fit)")
    parser.add_argument("--scale", default=posterior["scale"], choices=METHODS,
                        help="honest-scale method (default %(default)s, see docs/posterior.md)")
    parser.add_argument("--subsample", type=int, default=posterior["subsample"], metavar="N",
                        help="samples of the sampler's likelihood (default %(default)s; 0: all)")
    parser.add_argument("--seed", type=int, default=0, help="seed (default 0)")


def run(args: argparse.Namespace) -> int:
    """Run ``sgdstat sample``; returns 0 (an unconverged channel is reported, not an error)."""
    from sgdstat.commands.fit import parse_channels
    from sgdstat.data.dataset import Material
    from sgdstat.data.reference import CHANNELS
    from sgdstat.pipeline import sample_channel
    from sgdstat.results import FitFile, write_diagnostics, write_summary

    try:
        fit = FitFile.read(args.fit)
    except (OSError, ValueError) as err:
        raise UserError(f"cannot read the fit {args.fit}: {err}") from err
    if "channels" not in fit or "model" not in fit:
        raise UserError(f"{args.fit}: not a fit file of sgdstat fit")
    names = fit.channels
    if args.channels is not None:
        names = [CHANNELS[c] for c in parse_channels(args.channels)]
        missing = [c for c in names if c not in fit.channels]
        if missing:
            raise UserError(f"{args.fit}: no fit of channel(s) {', '.join(missing)}")
    if args.subsample < 0:
        raise UserError("--subsample must be >= 0")
    material = Material.from_file(args.file, name=fit.get("material"))
    posterior = {"scale": args.scale, "subsample": args.subsample}
    for channel in names:
        folder = Path(args.out) / channel
        folder.mkdir(parents=True, exist_ok=True)
        _log.info("%s: sampling the %s posterior", channel, fit.model)
        result = sample_channel(material, fit, channel, data=fit.get("data"),
                                posterior=posterior, seed=args.seed,
                                backend_path=folder / "chain.h5")
        result.inference_data().to_netcdf(folder / "idata.nc")
        write_summary(result.table, folder / "summary.csv")
        write_diagnostics(result.report(), folder / "diagnostics.json")
        diag = result.diagnostics
        state = "converged" if diag.converged else f"NOT converged ({diag.reason})"
        _log.info("%s: %s; exactness %s", channel, state, result.exactness.reason)
    _log.info("wrote %s", args.out)
    return 0
