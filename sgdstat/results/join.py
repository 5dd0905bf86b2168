"""The maximum-likelihood point next to the posterior summary, written once for the
result tables (:mod:`sgdstat.tables`) and the report (:mod:`sgdstat.report.material_tables`)."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping

import pandas as pd

from sgdstat.results.codec import as_float

__all__ = ["with_derived", "ml_vs_posterior"]

JOIN_COLUMNS = ("ml", "median", "lo95", "hi95", "sd")
"""Columns of :func:`ml_vs_posterior`; ``lo95, hi95`` are ``summary.csv``'s
``eti95_low, eti95_high`` (the 95% equal-tailed interval)."""


def with_derived(params: Mapping) -> dict[str, float]:
    """``params`` as floats plus the derived quantities (``ModelSpec.derived``, e.g. SGD's
    ``K``) of every model whose lobe parameters are all in ``params``."""
    from sgdstat.models.registry import MODELS

    out = {k: as_float(v) for k, v in params.items()}
    values = dict(out)
    for spec in MODELS.values():
        if all(n in params for n in spec.lobe_names):
            out.update({q: float(quantity(values)) for q, quantity in spec.derived.items()
                        if q not in out})
    return out


def ml_vs_posterior(params: Mapping, summary: pd.DataFrame,
                    quantities: Iterable[str] | None = None) -> pd.DataFrame:
    """One row per quantity: the maximum-likelihood value and the posterior summary.

    Parameters
    ----------
    params : mapping
        The channel's ML parameters (``FitFile.params``; JSON values are decoded).
    summary : pandas.DataFrame
        The channel's ``summary.csv`` (:func:`~sgdstat.results.files.read_summary`).
    quantities : iterable of str, optional
        Rows wanted, in order (default every row of ``summary``).

    Returns
    -------
    pandas.DataFrame
        Index the quantities, columns :data:`JOIN_COLUMNS` as floats; ``ml`` is NaN for a
        quantity the ML point does not determine.

    Raises
    ------
    KeyError
        ``"summary.csv has no row 'q'"`` for a wanted quantity missing from ``summary``.
    """
    names = list(summary.index if quantities is None else quantities)
    for q in names:
        if q not in summary.index:
            raise KeyError(f"summary.csv has no row {q!r}")
    ml = with_derived(params)
    rows = {q: {"ml": ml.get(q, math.nan), "median": float(summary.loc[q, "median"]),
                "lo95": float(summary.loc[q, "eti95_low"]),
                "hi95": float(summary.loc[q, "eti95_high"]), "sd": float(summary.loc[q, "sd"])}
            for q in names}
    return pd.DataFrame.from_dict(rows, orient="index", columns=list(JOIN_COLUMNS))
