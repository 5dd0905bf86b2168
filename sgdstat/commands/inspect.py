"""Describe a MERL .binary file: dims, valid samples and value range per channel.

Prints a table (or JSON with --json) of the number of valid samples and the min, max
and median BRDF (1/sr) of each channel. --plot writes incidence-plane slices: the cube
root of the BRDF against the signed outgoing angle theta_o (positive on the mirror side,
so the specular peak is at theta_o = theta_i), for several incidence angles theta_i,
one panel per channel, by nearest-bin lookup.
"""

from __future__ import annotations

import argparse
import json
import logging

import numpy as np

__all__ = [
    "NAME",
    "HELP",
    "THETA_I_DEG",
    "add_arguments",
    "run",
    "incidence_plane",
    "format_summary",
    "plot_incidence_plane",
]

NAME = "inspect"
HELP = "summarize a MERL .binary file (dims, valid samples, value range, plot)"

_log = logging.getLogger(__name__)

THETA_I_DEG = (0.0, 15.0, 30.0, 45.0, 60.0, 75.0)
"""Incidence angles of the plotted slices, degrees."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``sgdstat inspect``."""
    parser.add_argument("file", metavar="FILE.binary", help="MERL file to inspect")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.add_argument("--plot", metavar="PNG", help="write incidence-plane slices to PNG")


def incidence_plane(material, theta_i_deg=THETA_I_DEG, n_out: int = 361):
    """BRDF along the incidence plane for several incidence angles.

    Directions ``i = (sin theta_i, 0, cos theta_i)`` and ``o = (-sin theta_o, 0,
    cos theta_o)`` with signed ``theta_o`` in ``(-90, 90)`` degrees (``theta_o = theta_i``
    is the mirror direction), converted with :func:`sgdstat.predictive.incidence_plane`
    and looked up with :meth:`sgdstat.data.dataset.Material.lookup`.

    Parameters
    ----------
    material : Material
    theta_i_deg : sequence of float
        Incidence angles, degrees, ``m`` of them.
    n_out : int
        Number of outgoing angles.

    Returns
    -------
    theta_o_deg : ndarray, shape (n_out,)
    values : ndarray, shape (3, m, n_out), 1/sr
        NaN where the bin is invalid.
    """
    from sgdstat.predictive import incidence_plane as plane_angles

    edge = 90.0 * (1 - 1e-6)
    theta_o = np.radians(np.linspace(-edge, edge, n_out))
    theta_i = np.radians(np.asarray(theta_i_deg, float))
    values = [material.lookup(*plane_angles(ti, theta_o)) for ti in theta_i]
    return np.degrees(theta_o), np.stack(values, axis=1)


def format_summary(summary: dict) -> str:
    """Plain-text table of :meth:`sgdstat.data.dataset.Material.summary`."""
    nth, ntd, npd = summary["dims"]
    lines = [
        f"file: {summary['path']}",
        f"dims: {nth} x {ntd} x {npd} ({nth * ntd * npd} bins per channel)",
        f"{'channel':8s} {'n_valid':>9s} {'min':>11s} {'max':>11s} {'median':>11s}   (1/sr)",
    ]
    for color, s in summary["channels"].items():
        lines.append(
            f"{color:8s} {s['n_valid']:9d} {s['min']:11.4e} {s['max']:11.4e} {s['median']:11.4e}"
        )
    return "\n".join(lines)


def plot_incidence_plane(path, theta_o_deg, values, theta_i_deg=THETA_I_DEG, title="") -> None:
    """Write the slices of :func:`incidence_plane` as a PNG (cube-root BRDF axis).

    Parameters
    ----------
    path : str or path-like
    theta_o_deg : ndarray, shape (n_out,)
    values : ndarray, shape (3, m, n_out), 1/sr
    theta_i_deg : sequence of float, length m
    title : str
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12, 3.8), layout="constrained")
    axes = fig.subplots(1, 3, sharey=True)
    for c, (ax, color) in enumerate(zip(axes, ("red", "green", "blue"), strict=True)):
        for m, ti in enumerate(theta_i_deg):
            ax.plot(theta_o_deg, np.cbrt(values[c, m]), lw=1, label=f"{ti:g}")
        ax.set_title(color)
        ax.set_xlabel("signed theta_o (deg), mirror side > 0")
        ax.set_xlim(-90, 90)
    axes[0].set_ylabel("BRDF^(1/3)  (1/sr)^(1/3)")
    axes[-1].legend(title="theta_i (deg)", fontsize="small")
    fig.suptitle(title)
    fig.savefig(path, dpi=100)


def run(args: argparse.Namespace) -> int:
    """Print the summary; write the plot if asked."""
    from sgdstat.data.dataset import Material

    material = Material.from_file(args.file)
    summary = material.summary()
    print(json.dumps(summary, indent=2) if args.json else format_summary(summary))
    if args.plot:
        _log.info("plotting incidence-plane slices to %s", args.plot)
        theta_o, values = incidence_plane(material)
        plot_incidence_plane(args.plot, theta_o, values, title=f"{material.name}: incidence plane")
    return 0
