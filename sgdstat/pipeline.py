"""Per-material steps shared by the workflow scripts and the command line.

Each function takes a :class:`~sgdstat.data.dataset.Material` (or a path) and plain settings
(the sections of ``config/config.yaml``), calls the library and returns plain
JSON-friendly results, so a Snakemake script only reads inputs and writes outputs.
"""

from __future__ import annotations

import logging
import warnings
from collections.abc import Iterable, Mapping

from sgdstat.config import DEFAULTS
from sgdstat.data.dataset import Material, channel_kwargs
from sgdstat.data.reference import CHANNELS, published_materials, published_params

__all__ = ["fit_material", "sample_channel"]

_log = logging.getLogger(__name__)


def fit_material(
    material: Material,
    model: str,
    *,
    data: Mapping | None = None,
    kind: str = DEFAULTS["fit"]["likelihood"],
    subsample: int = DEFAULTS["fit"]["subsample"],
    seed: int = 0,
    channels: Iterable[str] = CHANNELS,
    laplace: bool = True,
    engine: str = DEFAULTS["fit"]["engine"],
) -> dict:
    """Maximum-likelihood fits of one model to the channels of one material.

    Logs a progress line per channel at INFO and the fit's warnings at WARNING
    (:mod:`sgdstat.log`).

    Parameters
    ----------
    material : Material
    model : str
        A registered model (:mod:`sgdstat.models.registry`).
    data : mapping, optional
        The ``data`` config section (cuts, weights; :func:`channel_kwargs`).
    kind : str
        Likelihood kind (:data:`sgdstat.fit.likelihood.KINDS`); defaults of this and the
        others that a config key sets are the schema's (:data:`sgdstat.config.DEFAULTS`).
    subsample : int
        Multi-start subsample size (0: all samples).
    seed : int
        Seed of the subsample.
    channels : iterable of str
        Channel names to fit.
    laplace : bool
        Compute the Laplace covariance and standard errors (needed by the sampler).
    engine : {"auto", "compiled", "symbolic"}
        Objective engine (:data:`sgdstat.fit.cbuild.ENGINES`).

    Returns
    -------
    dict
        ``{"material", "model", "kind", "data", "channels": {name: FitResult.to_dict()}}``;
        for a material of the published table each channel also holds
        ``objective_at_published``: the same objective (same likelihood kind, noise
        profiled) at the published SGD parameters, so a global fit has an objective at
        most that.
    """
    from sgdstat.fit import KINDS, Likelihood, fit_channel, objective_at

    if kind not in KINDS:
        raise ValueError(f"likelihood must be one of {KINDS}, got {kind!r}")
    kwargs = channel_kwargs(data or {})
    published = material.name in published_materials()
    out = {"material": material.name, "model": model, "kind": kind, "data": kwargs,
           "channels": {}}
    for channel in channels:
        cd = material.channel(channel, **kwargs)
        _log.info("%s %s: fitting %s to %d samples", material.name, channel, model, len(cd))
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            result = fit_channel(cd, model, kind, subsample=subsample or None, seed=seed,
                                 laplace=laplace, engine=engine)
        entry = result.to_dict()
        entry["warnings"] = list(dict.fromkeys(str(w.message) for w in caught))
        for msg in entry["warnings"]:
            _log.warning("%s %s: warning: %s", material.name, channel, msg)
        if published:
            obj, noise = objective_at(
                Likelihood(cd, "sgd", kind), published_params(material.name, channel),
                engine=engine,
            )
            entry["objective_at_published"] = obj
            entry["noise_at_published"] = noise
        _log.info("%s %s: %s, objective %.6g, %.1f s", material.name, channel, result.status,
                  result.objective, result.wall_time)
        out["channels"][channel] = entry
    return out


def sample_channel(
    material: Material,
    fit: Mapping,
    channel: str,
    *,
    data: Mapping | None = None,
    posterior: Mapping | None = None,
    seed: int = 0,
    backend_path=None,
):
    """emcee posterior of one channel, started from its maximum-likelihood fit.

    Parameters
    ----------
    material : Material
    fit : mapping
        Output of :func:`fit_material` for the posterior's model.
    channel : str
    data : mapping, optional
        The ``data`` config section.
    posterior : mapping, optional
        The ``posterior`` config section (``subsample``, ``scale``, ``priors``, sampler
        settings; :func:`~sgdstat.posterior.sampler.settings_from_config`).
    seed : int
    backend_path : path, optional
        emcee HDF5 chain file; an interrupted run resumes from it.

    Returns
    -------
    sgdstat.posterior.sampler.PosteriorResult
    """
    from sgdstat.posterior.sampler import sample_posterior, settings_from_config
    from sgdstat.results import FitFile

    fit = FitFile.of(fit)
    if not fit.entry(channel).get("params"):
        raise ValueError(
            f"material {material.name!r}, channel {channel}: the fit has no "
            "maximum-likelihood point to start the sampler from"
        )
    cd = material.channel(channel, **channel_kwargs(data or {}))
    return sample_posterior(
        cd,
        fit.model,
        fit.kind,
        fit.params(channel),
        seed=seed,
        backend_path=backend_path,
        **settings_from_config(posterior or {}),
    )
