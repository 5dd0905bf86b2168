"""Posterior summaries: natural-parameter draws, derived quantities, tables, InferenceData,
and the draws read back (:func:`read_posterior`, :func:`select_draws`).

Draw arrays follow ArviZ's ``(chain, draw)`` layout: one emcee walker per chain,
``array[nwalkers, ndraws]`` per parameter. Equal-tailed intervals are NumPy quantiles
(linear interpolation); the highest-density interval is ``arviz.hdi``. The calls work with
ArviZ 0.x (the only line on Python 3.11) and 1.x (arviz-base/arviz-stats, Python >= 3.12).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pandas as pd

__all__ = [
    "TABLE_COLUMNS",
    "natural_draws",
    "add_derived",
    "posterior_table",
    "to_inference_data",
    "read_posterior",
    "select_draws",
]

TABLE_COLUMNS = (
    "median",
    "mean",
    "sd",
    "eti68_low",
    "eti68_high",
    "eti95_low",
    "eti95_high",
    "hdi95_low",
    "hdi95_high",
)
"""Columns of :func:`posterior_table`: ETI = equal-tailed interval, HDI = highest density."""


def natural_draws(coords, kept) -> dict[str, np.ndarray]:
    """Map kept draws in the sampler's coordinates to natural parameters.

    Parameters
    ----------
    coords : object
        Has ``to_natural(x) -> dict of array[m]`` for ``x`` of shape ``array[m, ndim]``
        (:class:`sgdstat.posterior.density.BoxCoordinates`).
    kept : array[ndraws, nwalkers, ndim]
        Burnt-in, thinned chain.

    Returns
    -------
    dict of str to array[nwalkers, ndraws]
    """
    kept = np.asarray(kept, dtype=float)
    ndraws, nwalkers, ndim = kept.shape
    flat = np.swapaxes(kept, 0, 1).reshape(-1, ndim)
    nat = coords.to_natural(flat)
    return {k: np.asarray(v, dtype=float).reshape(nwalkers, ndraws) for k, v in nat.items()}


def add_derived(draws: Mapping[str, np.ndarray], model: str) -> dict[str, np.ndarray]:
    """Add the model's derived quantities (``ModelSpec.derived``; SGD: ``K = sgd_K(alpha,
    p)``, the SGD normalisation) to a draw dictionary.

    Parameters
    ----------
    draws : mapping of str to array[...]
    model : str
        A registered model (:mod:`sgdstat.models.registry`).

    Returns
    -------
    dict of str to array[...]
        A new dictionary with the input entries first.
    """
    from sgdstat.models.registry import get_model

    out = dict(draws)
    for name, quantity in get_model(model).derived.items():
        out[name] = np.asarray(quantity(out), dtype=float)
    return out


def posterior_table(draws: Mapping[str, np.ndarray], *, hdi_prob: float = 0.95) -> pd.DataFrame:
    """Summary table of posterior draws.

    Parameters
    ----------
    draws : mapping of str to array[...]
        Draws of each quantity (any shape; flattened).
    hdi_prob : float, optional
        Probability of the HDI column pair (default 0.95; the column names keep ``95``
        only for the default).

    Returns
    -------
    pandas.DataFrame
        Index: parameter names; columns :data:`TABLE_COLUMNS` (median, mean, sd,
        68% and 95% equal-tailed intervals, 95% HDI).
    """
    import arviz as az

    rows = {}
    for name, values in draws.items():
        x = np.asarray(values, dtype=float).reshape(-1)
        q = np.quantile(x, [0.5, 0.16, 0.84, 0.025, 0.975])
        # the probability is hdi's second parameter in ArviZ 0.x (hdi_prob) and 1.x (prob)
        hdi = np.asarray(az.hdi(x, hdi_prob), dtype=float).reshape(-1)
        rows[name] = [q[0], x.mean(), x.std(ddof=1), q[1], q[2], q[3], q[4], hdi[0], hdi[1]]
    table = pd.DataFrame.from_dict(rows, orient="index", columns=list(TABLE_COLUMNS))
    table.index.name = "parameter"
    return table


def to_inference_data(
    draws: Mapping[str, np.ndarray], *, log_prob=None, attrs: Mapping | None = None
):
    """Build InferenceData from natural-parameter draws.

    Parameters
    ----------
    draws : mapping of str to array[nwalkers, ndraws]
    log_prob : array[nwalkers, ndraws], optional
        Log posterior density of each draw (sampler coordinates), stored as
        ``sample_stats.lp``.
    attrs : mapping, optional
        Scalar or string attributes of the posterior group (diagnostics, honest
        scale); nested values must already be strings (e.g. JSON).

    Returns
    -------
    xarray.DataTree
        Groups ``posterior`` and ``sample_stats``, each made by
        ``arviz.convert_to_dataset``: ArviZ 1.x's InferenceData, and with either ArviZ
        line ``arviz.from_netcdf`` reads the file that ``.to_netcdf(path)`` writes.
    """
    import arviz as az
    import xarray as xr

    groups = {"posterior": az.convert_to_dataset(
        {k: np.asarray(v, dtype=float) for k, v in draws.items()})}
    if log_prob is not None:
        groups["sample_stats"] = az.convert_to_dataset(
            {"lp": np.asarray(log_prob, dtype=float)}, group="sample_stats")
    groups["posterior"].attrs.update(dict(attrs or {}))
    return xr.DataTree.from_dict(groups)


def read_posterior(path):
    """The ``posterior`` group of an InferenceData netCDF file (as written by
    :func:`to_inference_data`), loaded into memory.

    Reads the group with xarray alone: importing ArviZ (about 2 s, most of it SciPy's
    statistics and plotting modules) is not needed to read draws.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    xarray.Dataset
        Variables of shape ``(chain, draw)``, the group's attributes kept.
    """
    import xarray as xr

    with xr.open_dataset(path, group="posterior", engine="h5netcdf") as ds:
        return ds.load()


def select_draws(posterior, names, n: int, seed: int) -> dict:
    """A seeded random subset of the posterior draws (chains and draws pooled).

    Parameters
    ----------
    posterior : xarray.Dataset or mapping of str to array
        ``idata.posterior`` (variables of shape ``(chain, draw)``) or plain arrays.
    names : sequence of str
        Variables to return.
    n : int
        Draws wanted; all draws (in storage order) when ``n`` is at least their number.
    seed : int
        Seed of ``numpy.random.default_rng``; the chosen draws keep their storage order.

    Returns
    -------
    dict of str to ndarray, shape (min(n, total),)
    """
    flat = {k: np.asarray(posterior[k], dtype=float).reshape(-1) for k in names}
    total = len(next(iter(flat.values())))
    if n < 1:
        raise ValueError(f"need at least one draw, got n={n}")
    if n >= total:
        return flat
    index = np.sort(np.random.default_rng(seed).choice(total, size=n, replace=False))
    return {k: v[index] for k, v in flat.items()}
