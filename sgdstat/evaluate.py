"""Per-material evaluation: error metrics of every fitted model.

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
    "samples_geometry",
    "model_metrics",
    "fit_metrics",
    "published_metrics",
    "evaluate_material",
]

METRIC_NAMES = ("cbrt_rms", "cosine_l2", "log_rms")
"""Error metrics of :func:`model_metrics` (all: lower is better)."""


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
