"""Our refit against the published G1 approximation, row by row of the paper's table."""

from __future__ import annotations

import numpy as np
import pandas as pd

from sgdstat.g1fit.curve import _default_theta, _rms
from sgdstat.g1fit.exact import _exact_g1
from sgdstat.g1fit.minimax import fit_g1_curve

__all__ = ["COMPARISON_COLUMNS", "compare_with_published", "comparison_stats",
           "comparison_summary"]

COMPARISON_COLUMNS = (
    "material", "channel", "lambda", "c", "k", "theta0", "max_err", "rms_err",
    "published_max_err", "published_rms_err",
)
"""Columns of :func:`compare_with_published` (and of its CSV)."""


def compare_with_published(*, rows=None, theta=None, n_polish: int = 3) -> pd.DataFrame:
    """Refit the approximation for the published ``(alpha, p)`` and compare errors.

    For each row of :func:`sgdstat.data.reference.published_sgd` the exact ``G1`` is
    evaluated on ``theta``; our minimax fit and the published ``(lambda, c, k)`` of
    :func:`sgdstat.data.reference.published_g1` are measured against it on the same grid.

    Parameters
    ----------
    rows : sequence of int, optional
        Row positions (0..299) to compare; default all 300.
    theta : array_like, optional
        Grid, radians; default :func:`~.curve.theta_grid`.
    n_polish : int
        Minimax polishes per row (see :func:`~.minimax.fit_g1_curve`).

    Returns
    -------
    pandas.DataFrame
        Columns ``material, channel, lambda, c, k, theta0, max_err, rms_err,
        published_max_err, published_rms_err``, one row per compared row, in table
        order (index = row position).
    """
    from sgdstat.data.reference import published_g1, published_sgd
    from sgdstat.models.g1_approx import g1_approx

    sgd, g1 = published_sgd(), published_g1()
    if not (sgd[["material", "channel"]].equals(g1[["material", "channel"]])):
        raise RuntimeError("published SGD and G1 tables are not aligned")
    theta = _default_theta() if theta is None else np.asarray(theta, dtype=float)
    rows = range(len(sgd)) if rows is None else rows
    out = []
    for i in rows:
        y = _exact_g1(theta, sgd["alpha"].iloc[i], sgd["p"].iloc[i])
        fit = fit_g1_curve(theta, y, n_polish=n_polish)
        pub = g1_approx(theta, g1["lambda"].iloc[i], g1["c"].iloc[i], g1["k"].iloc[i]) - y
        out.append({
            "material": sgd["material"].iloc[i],
            "channel": sgd["channel"].iloc[i],
            "lambda": fit.lam,
            "c": fit.c,
            "k": fit.k,
            "theta0": fit.theta0,
            "max_err": fit.max_err,
            "rms_err": fit.rms_err,
            "published_max_err": float(np.abs(pub).max()),
            "published_rms_err": _rms(theta, pub),
        })
    return pd.DataFrame(out, index=list(rows), columns=list(COMPARISON_COLUMNS))


def comparison_stats(table: pd.DataFrame) -> dict:
    """Share of rows where our max error is not above the published one, and the
    median ratio ours / published.

    Parameters
    ----------
    table : pandas.DataFrame
        Output of :func:`compare_with_published` (or that CSV read back).

    Returns
    -------
    dict
        ``n_rows``, ``share_not_worse`` (in [0, 1]), ``median_ratio`` (of max errors),
        ``median_rms_ratio``.
    """
    ratio = table["max_err"] / table["published_max_err"]
    return {
        "n_rows": int(len(table)),
        "share_not_worse": float((table["max_err"] <= table["published_max_err"]).mean()),
        "median_ratio": float(ratio.median()),
        "median_rms_ratio": float((table["rms_err"] / table["published_rms_err"]).median()),
    }


def comparison_summary(table: pd.DataFrame) -> str:
    """One-line summary of :func:`comparison_stats`."""
    s = comparison_stats(table)
    return (
        f"g1fit vs published: max error <= published on {100 * s['share_not_worse']:.1f}% "
        f"of {s['n_rows']} rows; median ratio ours/published {s['median_ratio']:.3f} "
        f"(max error), {s['median_rms_ratio']:.3f} (RMS)"
    )
