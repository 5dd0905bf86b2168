"""Fit the seed's G1 approximation (lambda, c, k, theta0) to the exact SGD G1.

For the SGD parameters alpha and p, fits lambda, c and k (theta0 derived) of the
approximation G1 ~ 1 + lambda (1 - exp(c (theta - theta0)**k)) to the exact Smith
masking G1(theta; alpha, p) by minimax absolute error over a dense theta grid on
[0, pi/2] (see sgdstat.g1fit and docs/g1fit.md), and prints the parameters with the
maximum and RMS errors. Angles in radians.
"""

from __future__ import annotations

import argparse
import json
import math

from sgdstat.commands import UserError

__all__ = ["NAME", "HELP", "add_arguments", "run", "format_fit"]

NAME = "g1fit"
HELP = "fit the G1 approximation (lambda, c, k, theta0) for one (alpha, p)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``sgdstat g1fit``."""
    parser.add_argument("--alpha", type=float, required=True, help="SGD alpha (> 0)")
    parser.add_argument("--p", type=float, required=True, help="SGD p (>= 0)")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")


def format_fit(alpha: float, p: float, fit) -> str:
    """Plain-text report of a :class:`sgdstat.g1fit.G1Fit`.

    Parameters
    ----------
    alpha, p : float
        The SGD parameters that were fitted.
    fit : G1Fit

    Returns
    -------
    str
        One ``name value`` line per quantity.
    """
    return "\n".join(
        [
            f"alpha    {alpha:.6g}",
            f"p        {p:.6g}",
            f"lambda   {fit.lam:.10g}",
            f"c        {fit.c:.10g}  (log10 c = {fit.log10_c:.6f})",
            f"k        {fit.k:.10g}",
            f"theta0   {fit.theta0:.10g} rad",
            f"max_err  {fit.max_err:.4e}",
            f"rms_err  {fit.rms_err:.4e}",
            f"status   {fit.status} ({fit.n_starts} starts)",
        ]
    )


def run(args: argparse.Namespace) -> int:
    """Fit and print the result (text, or JSON with ``--json``)."""
    from sgdstat.g1fit import fit_g1

    if not (math.isfinite(args.alpha) and args.alpha > 0):
        raise UserError(f"--alpha must be a finite number > 0, got {args.alpha}")
    if not (math.isfinite(args.p) and args.p >= 0):
        raise UserError(f"--p must be a finite number >= 0, got {args.p}")
    fit = fit_g1(args.alpha, args.p)
    if args.json:
        print(json.dumps({"alpha": args.alpha, "p": args.p, **fit.to_dict()}, indent=2))
    else:
        print(format_fit(args.alpha, args.p, fit))
    return 0
