"""Per-material evaluation: error metrics of every fitted model, and the G1 refit over
the SGD posterior.

Metrics (:mod:`sgdstat.metrics`) are computed on the *fitted samples*: the samples of
:meth:`sgdstat.data.dataset.Material.channel` under the ``data`` config section (grazing and
``theta_d`` cuts, weights), the same samples the maximum-likelihood fit used (checked
against the fit's ``n_samples``). Each sample is weighted by ``count * weight``
(:func:`sgdstat.fit.likelihood.sample_weights`), as in the likelihood.

For every channel and model :func:`evaluate_material` reports

* ``cbrt_rms`` - RMS of ``cbrt(data) - cbrt(model)`` (the ``error`` column of the tables);
* ``cosine_l2`` - cosine-weighted L2 of Ngan, Durand & Matusik (EGSR 2005);
* ``log_rms`` - log metric of Löw et al. (EGSR 2012);
* ``loglike`` - the fit's weighted log-likelihood (noise parameters at their maximum);
* ``n_params`` - model plus noise parameters;
* ``bic`` - ``n_params ln(n_samples) - 2 loglike``.

For a material of the published table the same metrics are computed for the published
SGD parameters (Bagher et al. 2012), with the noise parameters profiled out on this data
(:func:`sgdstat.fit.objective_at`). The published parameters were not estimated on this
data, so their BIC uses the same formula but is a comparison of fit only.

All log-likelihoods of one material share the likelihood kind of the fits (different
kinds are not comparable, see :mod:`sgdstat.fit.likelihood`); mixed kinds raise.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from sgdstat.data.reference import CHANNELS, SGD_PARAMS, published_materials, published_params
from sgdstat.results import as_float

__all__ = [
    "METRIC_NAMES",
    "G1_QUANTITIES",
    "samples_geometry",
    "model_metrics",
    "fit_metrics",
    "published_metrics",
    "evaluate_material",
    "select_draws",
    "g1_band_theta",
    "g1_posterior_refit",
]

METRIC_NAMES = ("cbrt_rms", "cosine_l2", "log_rms")
"""Error metrics of :func:`model_metrics` (all: lower is better)."""

G1_QUANTITIES = ("lambda", "c", "log10_c", "k", "theta0", "max_err", "rms_err")
"""Quantities of the G1 approximation summarised over the posterior draws."""


def _where(material: str, channel: str) -> str:
    return f"material {material!r}, channel {channel}"


def samples_geometry(channel_data):
    """NumPy :class:`~sgdstat.models.cook_torrance.Geometry` of one channel's sample angles."""
    from sgdstat.backend import NUMPY
    from sgdstat.models.cook_torrance import Geometry

    cd = channel_data
    return Geometry(cd.theta_h, cd.theta_d, cd.phi_d, NUMPY)


def model_metrics(channel_data, model: str, params: Mapping, *, geometry=None) -> dict:
    """Error metrics of one parameter set on one channel's samples.

    Parameters
    ----------
    channel_data : sgdstat.data.dataset.ChannelData
        The fitted samples.
    model : str
        A registered model (:mod:`sgdstat.models.registry`).
    params : mapping
        The model's natural parameters (extra keys such as ``sigma`` are ignored).
    geometry : sgdstat.models.cook_torrance.Geometry, optional
        NumPy geometry of ``channel_data``'s angles (:func:`samples_geometry`), to share
        between the models of one channel; built when omitted.

    Returns
    -------
    dict
        ``{name: float}`` for :data:`METRIC_NAMES`.
    """
    from sgdstat.fit.likelihood import sample_weights
    from sgdstat.metrics import all_metrics
    from sgdstat.models.cook_torrance import brdf_at
    from sgdstat.models.distributions import get_distribution

    names = get_distribution(model).param_names
    cd = channel_data
    geometry = geometry if geometry is not None else samples_geometry(cd)
    values = brdf_at(model, {k: float(params[k]) for k in names}, geometry)
    return all_metrics(cd.value, np.broadcast_to(values, cd.value.shape), cd.cos_i,
                       sample_weights(cd))


def fit_metrics(channel_data, fit_entry: Mapping, model: str, *, geometry=None) -> dict:
    """Metrics, log-likelihood, parameter count and BIC of one channel's fit.

    Parameters
    ----------
    channel_data : sgdstat.data.dataset.ChannelData
        The fitted samples (same cuts as the fit).
    fit_entry : mapping
        One channel of a fit JSON (:meth:`sgdstat.fit.FitResult.to_dict`).
    model : str
    geometry : sgdstat.models.cook_torrance.Geometry, optional
        As in :func:`model_metrics`.

    Returns
    -------
    dict
        :data:`METRIC_NAMES` plus ``loglike``, ``n_params``, ``n_samples``, ``bic``,
        ``status``, ``success``.

    Raises
    ------
    ValueError
        If the fit was made on another number of samples than ``channel_data`` holds
        (other data cuts); the message names material and channel.
    """
    cd = channel_data
    n = int(fit_entry["n_samples"])
    if n != len(cd):
        raise ValueError(
            f"{_where(cd.material, cd.channel_name)}: the {model} fit used {n} samples but "
            f"the data config selects {len(cd)}; were the fit and the metrics run with "
            "the same data section?"
        )
    from sgdstat.metrics import bic

    loglike = as_float(fit_entry["loglike"])
    k = len(fit_entry["names"])
    return {
        **model_metrics(cd, model, fit_entry["params"], geometry=geometry),
        "loglike": loglike,
        "n_params": k,
        "n_samples": n,
        "bic": bic(loglike, k, n),
        "status": fit_entry["status"],
        "success": bool(fit_entry["success"]),
    }


def published_metrics(channel_data, kind: str, *, geometry=None) -> dict:
    """Metrics of the published SGD parameters on one channel's samples.

    The noise parameters are profiled out on these samples
    (:func:`sgdstat.fit.objective_at`), so ``loglike`` is the likelihood of the
    published lobe at its best noise level (``inf`` when it fits exactly).

    Parameters
    ----------
    channel_data : sgdstat.data.dataset.ChannelData
        Samples of a material of the published table.
    kind : str
        Likelihood kind of the fits.
    geometry : sgdstat.models.cook_torrance.Geometry, optional
        As in :func:`model_metrics`.

    Returns
    -------
    dict
        The published ``params``, :data:`METRIC_NAMES`, ``noise``, ``loglike``,
        ``n_params``, ``n_samples``, ``bic``, and the paper's ``K`` and
        ``paper_error`` (its ``error`` column, computed on the paper's data).
    """
    from sgdstat.data.reference import published_sgd
    from sgdstat.fit import Likelihood, objective_at
    from sgdstat.metrics import bic

    cd = channel_data
    params = published_params(cd.material, cd.channel_name)
    like = Likelihood(cd, "sgd", kind)
    _, noise = objective_at(like, params)
    # an exact fit (sigma = 0) has an infinite likelihood, as in FitResult.loglike
    loglike = float(like.loglike({**params, **noise})) if noise["sigma"] > 0 else math.inf
    table = published_sgd()
    row = table[(table["material"] == cd.material) & (table["channel"] == cd.channel_name)]
    k = len(SGD_PARAMS) + len(noise)
    return {
        "params": params,
        **model_metrics(cd, "sgd", params, geometry=geometry),
        "noise": {name: float(v) for name, v in noise.items()},
        "loglike": loglike,
        "n_params": k,
        "n_samples": len(cd),
        "bic": bic(loglike, k, len(cd)),
        "K": float(row["K"].iloc[0]),
        "paper_error": float(row["error"].iloc[0]),
    }


def evaluate_material(material, fits: Mapping[str, Mapping], *, data: Mapping | None = None,
                      channels=CHANNELS) -> dict:
    """Metrics of every fitted model (and of the published SGD) for one material.

    Parameters
    ----------
    material : sgdstat.data.dataset.Material
    fits : mapping of str to mapping
        Model name to fit JSON (:func:`sgdstat.pipeline.fit_material`).
    data : mapping, optional
        The ``data`` config section (cuts, weights) the fits used.
    channels : iterable of str

    Returns
    -------
    dict
        ``{"material", "kind", "models", "published", "channels": {channel:
        {"n_samples", "models": {model: fit_metrics}, "published": published_metrics or
        None}}}``.

    Raises
    ------
    ValueError
        If the fits belong to another material, mix likelihood kinds or lack a channel.
    """
    from sgdstat.data.dataset import channel_kwargs

    if not fits:
        raise ValueError(f"material {material.name!r}: no fit to evaluate")
    kinds = {fit["kind"] for fit in fits.values()}
    if len(kinds) != 1:
        raise ValueError(f"material {material.name!r}: fits mix likelihood kinds {sorted(kinds)}")
    kind = kinds.pop()
    for model, fit in fits.items():
        if fit["material"] != material.name or fit["model"] != model:
            raise ValueError(
                f"material {material.name!r}: fit file for {model!r} holds "
                f"{fit['model']!r} of material {fit['material']!r}"
            )
    published = material.name in published_materials()
    kwargs = channel_kwargs(data or {})
    out = {"material": material.name, "kind": kind, "models": list(fits),
           "published": published, "channels": {}}
    for channel in channels:
        cd = material.channel(channel, **kwargs)
        entry = {"n_samples": len(cd), "models": {}, "published": None}
        geometry = samples_geometry(cd)
        for model, fit in fits.items():
            if channel not in fit["channels"]:
                raise ValueError(f"{_where(material.name, channel)}: no {model} fit")
            entry["models"][model] = fit_metrics(cd, fit["channels"][channel], model,
                                                 geometry=geometry)
        if published:
            entry["published"] = published_metrics(cd, kind, geometry=geometry)
        out["channels"][channel] = entry
    return out


# ------------------------------------------------------------ G1 over the posterior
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


def g1_band_theta(n_uniform: int = 91, n_grazing: int = 90) -> np.ndarray:
    """Angles of the stored G1 band, radians: equispaced on ``[0, pi/2]`` plus angles
    geometric in ``pi/2 - theta`` from 1e-5 to 0.5 rad (the drop near grazing)."""
    w = np.concatenate([np.geomspace(1e-5, 0.5, n_grazing),
                        0.5 * np.pi - np.linspace(0.0, 0.5 * np.pi, n_uniform)])
    return np.unique(np.clip(0.5 * np.pi - w, 0.0, 0.5 * np.pi))


def _interval(values, level: float) -> dict:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    tail = 0.5 * (1.0 - level)
    if v.size == 0:
        return {"median": math.nan, "lower": math.nan, "upper": math.nan}
    lo, med, hi = np.quantile(v, [tail, 0.5, 1.0 - tail])
    return {"median": float(med), "lower": float(lo), "upper": float(hi)}


def g1_posterior_refit(alpha_draws, p_draws, *, alpha_ml: float, p_ml: float, material: str,
                       channel: str, level: float = 0.95, theta=None, band_theta=None,
                       n_polish: int = 3) -> dict:
    """Fit the G1 approximation at the maximum-likelihood ``(alpha, p)`` and over draws.

    Calls :func:`sgdstat.g1fit.fit_g1` at the ML point and
    :func:`sgdstat.g1fit.propagate` over the draws (which also fits at the posterior
    median), and summarises each quantity of :data:`G1_QUANTITIES` by the median and
    equal-tailed ``level`` interval of its per-draw values (``c`` from the per-draw
    ``c``; non-finite values are left out).

    Parameters
    ----------
    alpha_draws, p_draws : array_like, shape (n,)
        Posterior draws of the SGD ``alpha`` and ``p``.
    alpha_ml, p_ml : float
        Maximum-likelihood ``alpha`` and ``p``.
    material, channel : str
        Labels written to the result and used in messages.
    level : float
        Probability of the intervals and of the pointwise band.
    theta : array_like, optional
        Fit grid, radians (default :func:`sgdstat.g1fit.theta_grid`).
    band_theta : array_like, optional
        Angles of the stored band, radians (default :func:`g1_band_theta`).
    n_polish : int
        Minimax polishes of each multi-start fit.

    Returns
    -------
    dict
        JSON-ready: ``material, channel, level, n_draws``; ``point`` (the fit at the ML
        point: ``alpha, p`` and :meth:`G1Fit.to_dict`); ``posterior_median_fit`` (the
        same at the posterior median); ``draws`` (column name to list, one entry per
        draw: ``alpha, p, lambda, c, log10_c, k, theta0, max_err, rms_err, status``);
        ``intervals`` (quantity to ``median, lower, upper``); ``band`` (``theta``,
        radians, and the pointwise ``lower, median, upper`` of the fitted approximation
        over the draws, plus ``exact_ml``, the exact ``G1`` at the ML point, and
        ``exact_lower, exact_upper``, the pointwise band of the exact ``G1`` over the
        draws).
    """
    from sgdstat.g1fit import fit_g1, propagate
    from sgdstat.models.sgd import sgd_G1

    alpha = np.asarray(alpha_draws, dtype=float)
    p = np.asarray(p_draws, dtype=float)
    where = _where(material, channel)
    if alpha.size < 2:
        raise ValueError(f"{where}: need at least 2 posterior draws for the G1 refit")
    if not (np.all(alpha > 0) and np.all(p >= 0)):
        raise ValueError(f"{where}: draws need alpha > 0 and p >= 0")
    band_theta = g1_band_theta() if band_theta is None else np.asarray(band_theta, float)
    point = fit_g1(float(alpha_ml), float(p_ml), theta=theta, n_polish=n_polish)
    prop = propagate(alpha, p, theta=theta, band_theta=band_theta, level=level,
                     n_polish=n_polish)
    exact = sgd_G1(band_theta[None, :], alpha[:, None], p[:, None])
    tail = 0.5 * (1.0 - level)
    exact_lo, exact_hi = np.quantile(exact, [tail, 1.0 - tail], axis=0)
    draws = prop.draws
    return {
        "material": material,
        "channel": channel,
        "level": level,
        "n_draws": int(alpha.size),
        "point": {"alpha": float(alpha_ml), "p": float(p_ml), **point.to_dict()},
        "posterior_median_fit": {"alpha": float(np.median(alpha)), "p": float(np.median(p)),
                                 **prop.reference.to_dict()},
        "draws": {col: draws[col].tolist() for col in draws.columns},
        "intervals": {q: _interval(draws[q], level) for q in G1_QUANTITIES},
        "band": {
            "theta": band_theta.tolist(),
            "lower": prop.band_lower.tolist(),
            "median": prop.band_median.tolist(),
            "upper": prop.band_upper.tolist(),
            "exact_ml": np.asarray(sgd_G1(band_theta, float(alpha_ml), float(p_ml))).tolist(),
            "exact_lower": exact_lo.tolist(),
            "exact_upper": exact_hi.tolist(),
        },
    }
