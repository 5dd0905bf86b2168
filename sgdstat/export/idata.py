"""One ArviZ InferenceData file per material, from the posterior outputs of its channels.

Input: the per-channel folders ``results/posterior/<material>/<channel>/`` (``idata.nc``,
``diagnostics.json``, ``chain.h5``), the material's measurement and the cuts of its fit
(``data`` of the fit file). Output groups (netCDF groups written with xarray, without an
ArviZ constructor, in the layout ``arviz.from_netcdf`` reads; tested with ArviZ 0.23, not
yet with 1.x):

``posterior``, ``sample_stats``
    Every parameter (and ``K``), and ``lp``, with dimensions ``(chain, draw, channel)``;
    ``chain`` is the emcee walker. ``draws`` draws per walker, evenly spaced over each
    channel's kept (burnt-in, thinned) draws; the channels' chains differ in length and
    are independent posteriors, so their draws are paired by position.
``observed_data``
    ``y`` over ``obs``: the sampler's subsample of each channel (red, then green, then
    blue; :func:`sampler_subsample`), in the likelihood's transformed scale ``T(y)``
    (cube root of the BRDF for the cube-root kinds, sr^-1/3; see
    :mod:`sgdstat.fit.likelihood`). Coordinates along ``obs``: ``obs_channel``,
    ``theta_h``, ``theta_d``, ``phi_d`` (radians) and ``count`` (raw samples each stands
    for).
``log_likelihood``
    ``y`` ``(chain, draw, obs)``: ``log p(T(y_i) | theta)`` of each kept draw and
    observation (:meth:`~sgdstat.fit.likelihood.Likelihood.pointwise_loglike`):
    untempered, each observation once (not weighted by ``count``), without the
    transform's Jacobian and without the sampler's control variate. The draws come from
    the honest-scale posterior (its ``scale``, ``temper`` and ``n_eff`` in the
    attributes), so ``arviz.loo`` estimates the subsample's predictive accuracy under
    that approximation.
``posterior_predictive``
    ``y`` ``(chain, draw, obs)``: one new measurement per draw and observation in the
    same scale (:func:`sgdstat.predictive.predictive_draws`).
``prior``
    The sampled parameters (and ``K``) ``(chain, draw, channel)``, one chain of
    ``chains * draws`` draws from :class:`sgdstat.posterior.priors.Prior`.

The two ``(chain, draw, obs)`` groups are float32 (about ``8 * chains * draws * n_obs``
bytes together). Attributes of ``posterior``: ``material``, ``model``, ``kind`` and
``sgdstat`` (JSON: per channel ``temper``, ``n_eff``, ``n_sub``, ``converged``, ``reason``).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from sgdstat.config import DEFAULTS
from sgdstat.data.reference import CHANNELS
from sgdstat.results import read_diagnostics

__all__ = ["sampler_subsample", "material_inference_data", "write_inference_data"]


def sampler_subsample(channel_data, channel_dir):
    """The samples the posterior sampler's likelihood evaluated for one channel.

    Reconstructed, not stored: :func:`sgdstat.data.reductions.subsample` of the channel's fitted
    samples with the size ``n_sub`` of ``diagnostics.json`` and the sampler's seed, which
    the chain file records (``chain.h5``, attribute ``sgdstat_seed`` of group ``mcmc``),
    exactly as :func:`sgdstat.posterior.sampler.sample_posterior` draws it.

    Parameters
    ----------
    channel_data : sgdstat.data.dataset.ChannelData
        All fitted samples of the channel (the cuts of the posterior run).
    channel_dir : path-like
        ``results/posterior/<material>/<channel>``.

    Returns
    -------
    sgdstat.data.dataset.ChannelData

    Raises
    ------
    ValueError
        If a file lacks ``n_sub`` or the seed (the message names the file).
    """
    import h5py

    from sgdstat.data.reductions import subsample

    channel_dir = Path(channel_dir)
    diagnostics = read_diagnostics(channel_dir / "diagnostics.json")
    if "n_sub" not in diagnostics:
        raise ValueError(f"{channel_dir / 'diagnostics.json'}: no n_sub")
    with h5py.File(channel_dir / "chain.h5", "r") as fh:
        seed = fh["mcmc"].attrs.get("sgdstat_seed") if "mcmc" in fh else None
    if seed is None:
        raise ValueError(f"{channel_dir / 'chain.h5'}: no sampler seed (mcmc/sgdstat_seed)")
    return subsample(channel_data, int(diagnostics["n_sub"]), seed=int(seed))


def _evenly_spaced(n: int, k: int) -> np.ndarray:
    return np.round(np.linspace(0, n - 1, k)).astype(int)


def material_inference_data(material, posterior_dir, data: Mapping | None = None, *,
                            prior_config: Mapping | None = None,
                            draws: int = DEFAULTS["export"]["draws"], seed: int = 0) -> dict:
    """The groups of a material's InferenceData (see the module docstring).

    Parameters
    ----------
    material : sgdstat.data.dataset.Material
        The measurement the posterior was sampled on.
    posterior_dir : path-like
        ``results/posterior/<material>``, with one folder per channel.
    data : mapping, optional
        Keyword arguments of :meth:`~sgdstat.data.dataset.Material.channel` (the ``data`` of
        the posterior model's fit file).
    prior_config : mapping, optional
        Prior overrides of the posterior run (``prior_config`` of
        :func:`sgdstat.posterior.sampler.settings_from_config`).
    draws : int
        Draws per chain kept (at most every kept draw of the shortest channel).
    seed : int
        Seed of the prior draws and the posterior-predictive noise.

    Returns
    -------
    dict of str to xarray.Dataset
        ``posterior, sample_stats, observed_data, log_likelihood, posterior_predictive,
        prior``.
    """
    import xarray as xr

    from sgdstat.fit.likelihood import Likelihood
    from sgdstat.fit.transforms import parameter_space
    from sgdstat.posterior.priors import Prior
    from sgdstat.posterior.summary import add_derived
    from sgdstat.predictive import predictive_draws

    posterior_dir = Path(posterior_dir)
    post, reports = [], {}
    for channel in CHANNELS:
        path = posterior_dir / channel / "idata.nc"
        post.append((xr.open_dataset(path, group="posterior", engine="h5netcdf").load(),
                     xr.open_dataset(path, group="sample_stats", engine="h5netcdf").load()))
        reports[channel] = read_diagnostics(posterior_dir / channel / "diagnostics.json")
    model, kind = reports[CHANNELS[0]]["model"], reports[CHANNELS[0]]["kind"]
    if any((r["model"], r["kind"]) != (model, kind) for r in reports.values()):
        raise ValueError(f"{posterior_dir}: the channels were sampled with different models")
    nchain = post[0][0].sizes["chain"]
    kept = min(draws, *(p.sizes["draw"] for p, _ in post))
    index = [_evenly_spaced(p.sizes["draw"], kept) for p, _ in post]

    def stack(datasets):
        sel = [d.isel(draw=i).assign_coords(chain=np.arange(nchain), draw=np.arange(kept))
               for d, i in zip(datasets, index, strict=True)]
        return xr.concat(sel, dim=xr.DataArray(list(CHANNELS), dims="channel", name="channel"),
                         combine_attrs="drop").transpose("chain", "draw", "channel")

    posterior = stack([p for p, _ in post])
    posterior.attrs.update(material=material.name, model=model, kind=kind, sgdstat=json.dumps({
        c: {"temper": r["scale"]["temper"], "n_eff": r["scale"]["n_eff"], "n_sub": r["n_sub"],
            "converged": r["converged"],
            "reason": r["reason"]} for c, r in reports.items()}))
    space = parameter_space(model, kind)
    rng = np.random.default_rng(seed)
    obs, loglike, predictive, prior = [], [], [], []
    for channel in CHANNELS:
        sub = sampler_subsample(material.channel(channel, **(data or {})),
                                posterior_dir / channel)
        like = Likelihood(sub, model, kind)
        flat = {k: posterior[k].sel(channel=channel).values.reshape(-1) for k in space.names}
        loglike.append(like.pointwise_loglike(flat))
        predictive.append(predictive_draws(model, kind, flat, like.theta_h, like.theta_d,
                                           like.phi_d, seed=rng))
        obs.append({"y": like.target, "theta_h": like.theta_h, "theta_d": like.theta_d,
                    "phi_d": like.phi_d, "count": sub.count[sub.count * sub.weight > 0],
                    "obs_channel": np.full(like.n, channel)})
        prior.append(add_derived(Prior(space.names, prior_config).sample(nchain * kept, rng),
                                 model))
    cols = {k: np.concatenate([o[k] for o in obs]) for k in obs[0]}
    coords = {k: ("obs", v) for k, v in cols.items() if k != "y"}

    def per_obs(values):
        arr = np.concatenate(values, axis=1).astype(np.float32)
        return xr.Dataset({"y": (("chain", "draw", "obs"), arr.reshape(nchain, kept, -1))},
                          coords=coords)

    return {
        "posterior": posterior,
        "sample_stats": stack([s for _, s in post]),
        "observed_data": xr.Dataset({"y": ("obs", cols["y"])}, coords=coords),
        "log_likelihood": per_obs(loglike),
        "posterior_predictive": per_obs(predictive),
        "prior": xr.Dataset(
            {k: (("chain", "draw", "channel"),
                 np.stack([p[k] for p in prior], axis=-1)[None]) for k in prior[0]},
            coords={"channel": list(CHANNELS)}),
    }


def write_inference_data(groups: Mapping, path) -> None:
    """Write groups of :func:`material_inference_data` as one netCDF file (h5netcdf)."""
    path = Path(path)
    path.unlink(missing_ok=True)
    for name, ds in groups.items():
        ds.to_netcdf(path, group=name, mode="a", engine="h5netcdf")
