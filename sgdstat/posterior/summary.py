"""Posterior summaries: natural-parameter draws, derived quantities, tables, InferenceData.

Draw arrays follow ArviZ's ``(chain, draw)`` layout: one emcee walker per chain,
``array[nwalkers, ndraws]`` per parameter. Equal-tailed intervals are NumPy quantiles
(linear interpolation); the highest-density interval is ``arviz.hdi``.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pandas as pd

__all__ = ["TABLE_COLUMNS", "natural_draws", "add_derived", "posterior_table", "to_inference_data"]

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
    """Add derived quantities to a draw dictionary.

    For ``model == "sgd"`` adds ``K = sgd_K(alpha, p)``, the SGD normalisation
    (:func:`sgdstat.models.sgd.sgd_K`). Other models get no derived quantity.

    Parameters
    ----------
    draws : mapping of str to array[...]
    model : str

    Returns
    -------
    dict of str to array[...]
        A new dictionary with the input entries first.
    """
    out = dict(draws)
    if model.lower() == "sgd":
        from sgdstat.models.sgd import sgd_K

        out["K"] = np.asarray(sgd_K(out["alpha"], out["p"]), dtype=float)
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
        hdi = np.asarray(az.hdi(x, hdi_prob=hdi_prob), dtype=float).reshape(-1)
        rows[name] = [q[0], x.mean(), x.std(ddof=1), q[1], q[2], q[3], q[4], hdi[0], hdi[1]]
    table = pd.DataFrame.from_dict(rows, orient="index", columns=list(TABLE_COLUMNS))
    table.index.name = "parameter"
    return table


def to_inference_data(
    draws: Mapping[str, np.ndarray], *, log_prob=None, attrs: Mapping | None = None
):
    """Build ArviZ InferenceData from natural-parameter draws.

    Parameters
    ----------
    draws : mapping of str to array[nwalkers, ndraws]
    log_prob : array[nwalkers, ndraws], optional
        Log posterior density of each draw (sampler coordinates), stored as
        ``sample_stats.lp``.
    attrs : mapping, optional
        Scalar or string attributes of the posterior group (diagnostics, scale
        correction); nested values must already be strings (e.g. JSON).

    Returns
    -------
    arviz.InferenceData
        Write it with ``idata.to_netcdf(path)``.
    """
    import arviz as az

    sample_stats = None if log_prob is None else {"lp": np.asarray(log_prob, dtype=float)}
    idata = az.from_dict(
        posterior={k: np.asarray(v, dtype=float) for k, v in draws.items()},
        sample_stats=sample_stats,
    )
    idata.posterior.attrs.update(dict(attrs or {}))
    return idata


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

