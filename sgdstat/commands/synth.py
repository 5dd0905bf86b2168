"""Write a synthetic MERL .binary file from a published material's parameters.

The model (SGD, or Beckmann/GGX with a lobe width matched to the published SGD fit, see
sgdstat.data.synth.params_from_sgd) is evaluated on the MERL grid, observed with noise
(sgdstat.data.synth.NoiseModel: of the cube root, cbrt(obs) = cbrt(model) + eps, or
multiplicative, obs = model * exp(eps + g)) and written in the standard MERL format. The
same seed gives the same bytes.
"""

from __future__ import annotations

import argparse
import logging

from sgdstat.commands import UserError

__all__ = ["NAME", "HELP", "add_arguments", "run"]

NAME = "synth"
HELP = "write a synthetic MERL .binary file with known parameters and noise"

_log = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``sgdstat synth``."""
    from sgdstat.config import DEFAULTS
    from sgdstat.data.merl_io import MERL_DIMS
    from sgdstat.data.synth import NOISE_KINDS
    from sgdstat.models.registry import names

    synthetic = DEFAULTS["synthetic"]

    parser.add_argument("--material", required=True, help="material of the published table")
    parser.add_argument("--out", required=True, metavar="FILE.binary", help="output file")
    parser.add_argument("--model", default=synthetic["model"], choices=names())
    parser.add_argument(
        "--noise",
        default=synthetic["noise"],
        choices=NOISE_KINDS,
        help="independent residual eps: of the cube root (gaussian-cbrt, the default "
             "likelihood's noise), of ln(1 + value cos theta_i) (gaussian-log, the "
             "gaussian_log likelihood's) or of the log (lognormal, student-t); "
             "default %(default)s",
    )
    parser.add_argument(
        "--sigma",
        type=float,
        default=synthetic["sigma"],
        help="sd (gaussian-cbrt, in sr^-1/3; gaussian-log; lognormal) or scale (student-t) "
             "of eps "
             "(default %(default)g)",
    )
    parser.add_argument("--dof", type=float, help="degrees of freedom of student-t noise")
    parser.add_argument(
        "--corr-length",
        type=float,
        metavar="L",
        help="correlation length of a smooth component g over (theta_h, theta_d) bins",
    )
    parser.add_argument("--corr-sigma", type=float, metavar="S", help="sd of that component")
    parser.add_argument(
        "--dropout",
        type=float,
        default=synthetic["dropout"],
        metavar="R",
        help="fraction of samples stored invalid at random (default %(default)g)",
    )
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument(
        "--grid",
        type=int,
        nargs=3,
        metavar=("NTH", "NTD", "NPD"),
        default=MERL_DIMS,
        help=f"grid dims (default {' '.join(map(str, MERL_DIMS))}, MERL's own)",
    )


def run(args: argparse.Namespace) -> int:
    """Synthesize and write the file."""
    from pathlib import Path

    from sgdstat.data.merl_io import write_merl
    from sgdstat.data.reference import published_materials
    from sgdstat.data.synth import NoiseModel, synthesize

    if args.material not in published_materials():
        raise UserError(
            f"unknown material {args.material!r}: not in the published table "
            f"({len(published_materials())} MERL materials, e.g. alum-bronze, white-paint)"
        )
    if (args.corr_length is None) != (args.corr_sigma is None):
        raise UserError("--corr-length and --corr-sigma go together")
    if min(args.grid) <= 0:
        raise UserError(f"--grid dims must be positive, got {' '.join(map(str, args.grid))}")
    if not Path(args.out).resolve().parent.is_dir():
        raise UserError(f"{args.out}: the output folder does not exist")
    if args.dof is not None and args.noise != "student-t":
        raise UserError("--dof applies to --noise student-t only")
    try:
        noise = NoiseModel(
            kind=args.noise,
            sigma=args.sigma,
            dof=args.dof,
            corr_length=args.corr_length,
            corr_sigma=args.corr_sigma or 0.0,
            dropout=args.dropout,
        )
    except ValueError as exc:
        raise UserError(str(exc)) from exc
    material = synthesize(
        args.model,
        args.material,
        dims=tuple(args.grid),
        noise=noise,
        seed=args.seed,
        name=args.material,
    )
    write_merl(args.out, material.values)
    _log.info("wrote %s", args.out)
    return 0
