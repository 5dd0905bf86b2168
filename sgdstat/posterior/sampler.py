"""The posterior of one channel: the one builder used by the workflow, the CLI and SBC.

:func:`sample_posterior` goes from a channel's samples and its maximum-likelihood fit to
checked posterior draws:

1. **honest scale** (:func:`sgdstat.posterior.scale.honest_scale`): the misfit model of
   the fit's residuals on the grid, the sandwich covariance and the adjustment of the
   likelihood point (or a temper, or nothing);
2. **cheap density**: a stratified subsample (:func:`sgdstat.data.reductions.subsample`) of
   ``n_sub`` samples whose ``count`` keeps the full data's total weight, corrected by a
   second-order control variate around the likelihood point of the mode
   (:mod:`sgdstat.posterior.control_variate`);
3. **start**: the mode of the exact density and its Laplace covariance in the sampler's
   box coordinates (:func:`sgdstat.posterior.mode.posterior_mode`, from the fit moved
   inside the prior support by :func:`start_inside`), which centre the walkers and the
   ``laplace`` proposal;
4. **sampling** (:func:`sgdstat.posterior.ensemble.run_ensemble`) until converged;
5. **exactness** (:func:`sgdstat.posterior.exactness.check_exactness`): the exact
   full-data density at ``exact_draws`` draws against the sampler's. When it fails, the
   channel is sampled again with a subsample four times larger (up to all samples) in its
   own HDF5 group; a channel that still fails is reported not converged, with the reason;
6. natural draws, derived ``K`` (SGD) and the summary table.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np

from sgdstat.config import DEFAULTS
from sgdstat.posterior.density import Coordinates, LogPosterior, batched_loglike
from sgdstat.posterior.ensemble import (
    EnsembleResult,
    SamplerConfig,
    laplace_walkers,
    run_ensemble,
)
from sgdstat.posterior.moves import DEFAULT_MOVES, LaplaceProposal

__all__ = [
    "SUBSAMPLE_GROWTH",
    "PosteriorResult",
    "start_inside",
    "sample_posterior",
    "settings_from_config",
]

SUBSAMPLE_GROWTH = 4
"""Factor by which the subsample grows when the exactness check fails."""


def start_inside(coords, prior, y):
    """Move a starting point onto the prior support.

    A maximum-likelihood point can lie outside the prior (e.g. a fitted ``sigma`` above
    the prior's upper end); its natural values are clipped with ``prior.clip`` to
    ``1e-6`` (relative) inside the bounds.

    Parameters
    ----------
    coords : sgdstat.posterior.density.Coordinates
    prior : Prior
    y : array[ndim]
        A point in the sampler's coordinates.

    Returns
    -------
    array[ndim]
        ``y`` itself when already inside.
    """
    y = np.asarray(y, dtype=float)
    natural = coords.to_natural(y[None, :])
    if np.isfinite(prior.log_prob(natural)[0]):
        return y
    return coords.from_natural(prior.clip(natural, 1e-6))[0]


@dataclass
class PosteriorResult:
    """Posterior of one channel (see :func:`sample_posterior`).

    Attributes
    ----------
    model, kind : str
    ensemble : EnsembleResult
        Raw chain in the sampler's (box) coordinates and its diagnostics.
    draws : dict of str to array[nwalkers, ndraws]
        Kept draws in natural units, plus derived quantities (``K`` for SGD).
    table : pandas.DataFrame
        :func:`sgdstat.posterior.summary.posterior_table` of ``draws``.
    scale : sgdstat.posterior.scale.HonestScale
    exactness : sgdstat.posterior.exactness.Exactness
    n_sub : int
        Samples in the likelihood of the accepted run.
    subsample_index : ndarray of int
        Positions of those samples among the channel's (``ChannelData``) samples.
    attempts : int
        Runs made (a failed exactness check starts a new one with a larger subsample).
    engine : str
        Engine used, ``"compiled"`` or ``"symbolic"`` (:data:`sgdstat.fit.cbuild.ENGINES`).
    mode : sgdstat.posterior.mode.PosteriorMode
    moves : str
    group : str
        HDF5 group of the accepted run in the chain file.
    coords : sgdstat.posterior.density.Coordinates
        The sampler's coordinates (``coords.to_natural`` maps chain rows to parameters).
    """

    model: str
    kind: str
    ensemble: EnsembleResult
    draws: dict
    table: object
    scale: object
    exactness: object
    n_sub: int
    subsample_index: np.ndarray
    attempts: int = 1
    engine: str = "symbolic"
    mode: object = None
    moves: str = DEFAULT_MOVES
    group: str = "mcmc"
    coords: object = None

    @property
    def diagnostics(self):
        """Diagnostics of the chain, with a failed exactness check as non-convergence."""
        d = self.ensemble.diagnostics
        if self.exactness is None or self.exactness.passed:
            return d
        reason = f"density check failed: {self.exactness.reason}"
        return replace(d, converged=False,
                       reason=reason if d.converged else f"{d.reason}; {reason}")

    def report(self) -> dict:
        """JSON-friendly summary: diagnostics, honest scale, exactness, sizes."""
        diag = self.diagnostics
        return {
            "model": self.model,
            "kind": self.kind,
            "converged": bool(diag.converged),
            "reason": diag.reason,
            "diagnostics": {**diag.as_dict(), "restarts": int(self.ensemble.restarts)},
            "scale": self.scale.as_dict(),
            "exactness": None if self.exactness is None else self.exactness.as_dict(),
            "n_sub": int(self.n_sub),
            "attempts": int(self.attempts),
            "group": self.group,
            "engine": self.engine,
            "moves": self.moves,
            "mode": self.mode.as_dict() if self.mode is not None else None,
        }

    def inference_data(self):
        """ArviZ InferenceData of the natural draws, with ``lp`` and the report as attrs."""
        import json

        from sgdstat.posterior.summary import to_inference_data

        d = self.ensemble.diagnostics
        lp = self.ensemble.log_prob[d.burn :: d.thin].T
        return to_inference_data(
            self.draws, log_prob=lp, attrs={"sgdstat": json.dumps(self.report())}
        )


_log = logging.getLogger(__name__)


def sample_posterior(
    data,
    model: str,
    kind: str,
    fit: Mapping,
    *,
    prior_config: Mapping | None = None,
    scale: str = DEFAULTS["posterior"]["scale"],
    n_sub: int = DEFAULTS["posterior"]["subsample"],
    config: SamplerConfig | None = None,
    seed: int = 0,
    backend_path=None,
    engine: str = DEFAULTS["posterior"]["engine"],
    exact_draws: int = DEFAULTS["posterior"]["exact_draws"],
) -> PosteriorResult:
    """Posterior of one channel, started from its maximum-likelihood fit (module docstring).

    The defaults of the arguments that the ``posterior`` config section sets are the
    schema's (:data:`sgdstat.config.DEFAULTS`).

    Parameters
    ----------
    data : sgdstat.data.dataset.ChannelData
        All samples of the channel (native grid).
    model : str
        A registered model (:mod:`sgdstat.models.registry`).
    kind : str
        Likelihood kind of :class:`sgdstat.fit.likelihood.Likelihood`.
    fit : mapping of str to float
        The maximum-likelihood point in natural units (``FitResult.params``: every model
        and noise parameter, on its bounds where the fit is).
    prior_config : mapping, optional
        Prior overrides (:class:`sgdstat.posterior.priors.Prior`).
    scale : {"sandwich", "temper", "none"}
        Honest-scale method (:data:`sgdstat.posterior.scale.METHODS`).
    n_sub : int
        Samples of the first run's subsample (0 or at least ``len(data)``: all samples,
        no control variate).
    config : SamplerConfig, optional
    seed : int
        Seeds the subsample, the initial walkers and emcee.
    backend_path : str or Path, optional
        HDF5 chain file (resumed when it holds a started run).
    engine : {"auto", "compiled", "symbolic"}
        Likelihood evaluation (:data:`sgdstat.fit.cbuild.ENGINES`): the walkers'
        log-likelihood and the derivatives (mode, control variate, Hessian) from
        compiled C, or from NumPy and CasADi AD of the symbolic likelihood.
    exact_draws : int
        Draws of the exactness check.

    Returns
    -------
    PosteriorResult
    """
    from sgdstat.data.reductions import subsample
    from sgdstat.fit.batch_kernel import BatchLoglike
    from sgdstat.fit.cbuild import check_engine
    from sgdstat.fit.likelihood import Likelihood, sample_weights
    from sgdstat.posterior.control_variate import quadratic_correction
    from sgdstat.posterior.exactness import check_exactness, spread_draws
    from sgdstat.posterior.mode import posterior_mode
    from sgdstat.posterior.priors import Prior
    from sgdstat.posterior.scale import honest_scale
    from sgdstat.posterior.summary import add_derived, natural_draws, posterior_table

    check_engine(engine, "posterior")
    config = config or SamplerConfig()
    full = Likelihood(data, model, kind)
    space = full.space
    prior = Prior(space.names, prior_config)
    missing = set(space.names) - set(fit)
    if missing:
        raise ValueError(f"the fit has no value for {sorted(missing)}")
    fitted = space.project({n: np.array([float(fit[n])]) for n in space.names})
    # parameters on a bound are held there, unless the fit lies outside the prior's
    # support (a prior narrower than the fit's bounds), whose posterior is then elsewhere
    inside = np.isfinite(prior.log_prob(fitted)[0])
    coords = Coordinates(space, np.asarray(space.to_box(fitted), float).reshape(-1),
                         space.active(fitted) if inside else ())
    keep = sample_weights(data) > 0
    indices = np.column_stack([data.i, data.j, data.k])[keep]
    honest = honest_scale(scale, full, coords, indices, tuple(data.dims),
                          engine=engine, seed=seed)
    if config.progress:
        pinned = f", pinned on a bound: {', '.join(coords.pinned)}" if coords.pinned else ""
        _log.info("%s scale: n_eff %.3g of %d (range %.3g-%.3g)%s", honest.method,
                  honest.n_eff, honest.n, *honest.n_eff_range, pinned)
    shape_only = LogPosterior(None, coords, prior, temper=honest.temper,
                              adjustment=honest.adjustment)
    x_start = start_inside(coords, prior, coords.x_hat)
    mode = posterior_mode(full, shape_only, x_start, engine=engine)
    u_mode = shape_only.likelihood_point(mode.z[None, :])[0]
    exact = LogPosterior(batched_loglike(full, engine), coords, prior, temper=honest.temper,
                         adjustment=honest.adjustment)
    size = len(data) if n_sub <= 0 else min(int(n_sub), len(data))
    attempt, group = 1, "mcmc"
    while True:
        if size < len(data):
            sub = subsample(data, size, seed=seed)
            like = Likelihood(sub, model, kind, space=space)
            cv = quadratic_correction(full, like, u_mode, temper=honest.temper,
                                      engine=engine)
            loglike, index = batched_loglike(like, engine), _kept_positions(data, sub)
        else:
            sub, cv, loglike, index = data, None, exact.loglike, np.arange(len(data))
        post = LogPosterior(loglike, coords, prior, temper=honest.temper,
                            adjustment=honest.adjustment, control_variate=cv)
        init = laplace_walkers(mode.z, mode.covariance, config.nwalkers, post, seed,
                               max_tries=config.max_init_tries)
        ens = run_ensemble(post, init, coords.names, seed=seed, config=config,
                           backend_path=backend_path, group=group,
                           laplace=LaplaceProposal(mode.z, mode.covariance))
        d = ens.diagnostics
        flat = ens.flat()
        log_prob = ens.log_prob[d.burn :: d.thin].reshape(-1)
        pick = spread_draws(flat, exact_draws)
        check = check_exactness(exact, flat[pick], log_prob[pick], x_start)
        if config.progress:
            _log.info("exactness (%d of %d samples): %s; sd %.3g nats, likelihood gap to "
                      "the fit %.3g (median %.3g)", len(sub), len(data), check.reason,
                      check.sd, check.ml_gap, check.gap_median)
        if check.passed or size >= len(data):
            break
        attempt += 1
        size = min(SUBSAMPLE_GROWTH * size, len(data))
        group = f"mcmc_{size}"
    draws = add_derived(natural_draws(coords, ens.kept()), model)
    return PosteriorResult(
        model=model,
        kind=kind,
        ensemble=ens,
        draws=draws,
        table=posterior_table(draws),
        scale=honest,
        exactness=check,
        n_sub=len(sub),
        subsample_index=index,
        attempts=attempt,
        engine="compiled" if isinstance(loglike, BatchLoglike) else "symbolic",
        mode=mode,
        moves=config.moves,
        group=group,
        coords=coords,
    )


def _kept_positions(data, sub) -> np.ndarray:
    """Positions in ``data`` of the samples of the subsample ``sub`` (same grid cells)."""
    dims = tuple(int(v) for v in data.dims)
    cells = np.ravel_multi_index((data.i, data.j, data.k), dims)
    kept = np.ravel_multi_index((sub.i, sub.j, sub.k), dims)
    return np.flatnonzero(np.isin(cells, kept))


def settings_from_config(posterior: Mapping) -> dict:
    """Keyword arguments of :func:`sample_posterior` from the workflow's ``posterior`` section.

    Parameters
    ----------
    posterior : mapping
        ``config["posterior"]`` of ``config/config.yaml``, validated against the schema
        (which fills every default): ``subsample``, ``scale`` (honest-scale method),
        ``nwalkers``, ``max_steps``, ``moves``, ``tau_factor`` (chain length in
        ``tau_max`` units), ``ess_min`` (bulk and tail ESS minimum), ``rhat_max`` (split
        R-hat bound), ``exact_draws``, ``priors`` (``rho_scale``: half-normal scale of
        ``rho_d`` and ``rho_s``; ``F0_max``: upper end of ``F0``; any
        :class:`~sgdstat.posterior.priors.Prior` entry is passed on), ``engine``
        (:data:`sgdstat.fit.cbuild.ENGINES`). Keys left out keep :func:`sample_posterior`'s and
        :class:`SamplerConfig`'s defaults.

    Returns
    -------
    dict
        ``scale``, ``n_sub``, ``config`` (:class:`SamplerConfig`), ``prior_config``,
        ``engine``, ``exact_draws``, for the keys given.
    """
    from sgdstat.posterior.diagnostics import ConvergenceCriteria
    from sgdstat.posterior.priors import default_priors

    priors = dict(posterior.get("priors", {}))
    prior_config = {}
    if "rho_scale" in priors:
        rho = float(priors.pop("rho_scale"))
        prior_config["rho_d"] = {"dist": "halfnormal", "scale": rho}
        prior_config["rho_s"] = {"dist": "halfnormal", "scale": rho}
    if "F0_max" in priors:
        prior_config["fresnel"] = {**default_priors()["fresnel"],
                                   "f0_max": float(priors.pop("F0_max"))}
    prior_config.update(priors)
    criteria = {key: float(posterior[name]) for key, name in
                (("min_tau_multiple", "tau_factor"), ("ess_min", "ess_min"),
                 ("rhat_max", "rhat_max")) if name in posterior}
    sampler = {key: cast(posterior[key]) for key, cast in
               (("nwalkers", int), ("max_steps", int), ("moves", str)) if key in posterior}
    out = {"prior_config": prior_config,
           "config": SamplerConfig(**sampler, criteria=ConvergenceCriteria(**criteria))}
    for key, name, cast in (("scale", "scale", str), ("n_sub", "subsample", int),
                            ("engine", "engine", str), ("exact_draws", "exact_draws", int)):
        if name in posterior:
            out[key] = cast(posterior[name])
    return out
