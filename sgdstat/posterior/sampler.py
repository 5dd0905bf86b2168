"""Affine-invariant ensemble sampling (emcee) in unconstrained coordinates.

The sampled density of ``z`` (unconstrained, ``array[nwalkers, ndim]``) is

    log p(z) = temper * loglike(theta(z)) + log prior(theta(z)) + log |d theta / d z|,

with ``theta = space.to_natural(z)``; ``temper`` is 1 for the plain posterior and the
``n_eff / n`` factor of :mod:`sgdstat.posterior.scale` for the power posterior. The
log-density is vectorised: emcee (``vectorize=True``) passes each half-ensemble of its
red-blue moves as one ``array[nwalkers/2, ndim]`` and the likelihood is evaluated once
per call on all walkers inside the prior support.

Runs proceed in chunks of ``chunk`` steps until the chain passes every criterion of
:func:`sgdstat.posterior.diagnostics.diagnose` (at least ``min_tau_multiple * tau_max``
long in emcee's integrated autocorrelation time, split R-hat, bulk/tail ESS,
acceptance) or ``max_steps`` is reached. Chains go to an emcee HDF5 backend file
(group ``mcmc``) when a path is given, written once per chunk. The file stores the
generator state of its last step and emcee restores it when a sampler is created on an
existing file, and the stopping rule is evaluated only at chunk boundaries from the
stored chain, so an interrupted run resumed with the same arguments ends with the same
chain as an uninterrupted one (tested).
"""

from __future__ import annotations

import copy
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields, replace

import numpy as np

from sgdstat.posterior.diagnostics import (
    ConvergenceCriteria,
    Diagnostics,
    autocorr_times,
    diagnose,
    long_enough,
)
from sgdstat.posterior.moves import DEFAULT_MOVES, LaplaceProposal, laplace_root, make_moves

__all__ = [
    "ENGINES",
    "SamplerConfig",
    "batched_loglike",
    "LogPosterior",
    "start_inside",
    "laplace_walkers",
    "EnsembleResult",
    "run_ensemble",
    "PosteriorResult",
    "sample_posterior",
    "sampler_start",
    "settings_from_config",
]


@dataclass(frozen=True)
class SamplerConfig:
    """Settings of :func:`run_ensemble`.

    Attributes
    ----------
    nwalkers : int
        Number of walkers (default 32; must exceed ``2 * ndim``).
    chunk : int
        Steps between convergence checks (default 500).
    max_steps : int
        Hard limit on the chain length (default 20000).
    moves : str
        One of :data:`~sgdstat.posterior.moves.MOVES` (:func:`~sgdstat.posterior.moves.make_moves`).
        ``"laplace"`` (default): half the steps an independence step from a Student-t
        around the mode with the Laplace covariance, the rest differential evolution;
        ``"de"``: emcee's ``DEMove`` (0.8) and ``DESnookerMove`` (0.2), ter Braak &
        Vrugt (2008); ``"stretch"``: Goodman & Weare's stretch move with ``a = 2``.
    progress : bool
        Print a line per chunk to stderr (default True).
    max_init_tries : int
        Redraws of initial walkers outside the support before shrinking (default 100).
    give_up_after : float
        Fraction of ``max_steps`` (default 0.25) from which a chain is stopped, not
        converged, at a chunk boundary where ``min_tau_multiple * tau_max`` already
        exceeds ``max_steps``: the length criterion cannot be met in time, because the
        ``tau`` estimate of a slowly mixing chain grows with its length. 1 disables it.
    criteria : ConvergenceCriteria
        Stopping and ``converged`` thresholds.
    """

    nwalkers: int = 32
    chunk: int = 500
    max_steps: int = 20000
    moves: str = DEFAULT_MOVES
    progress: bool = True
    max_init_tries: int = 100
    give_up_after: float = 0.25
    criteria: ConvergenceCriteria = field(default_factory=ConvergenceCriteria)

    @classmethod
    def from_config(cls, config: Mapping | None) -> SamplerConfig:
        """Build from a mapping (e.g. the ``posterior.sampler`` config section).

        Keys are the attribute names; ``criteria`` may be a mapping of
        :class:`ConvergenceCriteria` fields. Unknown keys raise ``ValueError``.
        """
        config = dict(config or {})
        known = {f.name for f in fields(cls)}
        unknown = set(config) - known
        if unknown:
            raise ValueError(f"unknown sampler settings {sorted(unknown)}")
        crit = config.pop("criteria", None)
        if isinstance(crit, Mapping):
            crit = dict(crit)
            if "acceptance_range" in crit:
                crit["acceptance_range"] = tuple(crit["acceptance_range"])
            config["criteria"] = ConvergenceCriteria(**crit)
        elif crit is not None:
            config["criteria"] = crit
        return cls(**config)


class LogPosterior:
    """Vectorised log posterior density in unconstrained coordinates.

    Parameters
    ----------
    loglike : callable
        ``loglike(natural) -> array[n]`` where ``natural`` maps each name to
        ``array[n, 1]`` (the contract of ``Likelihood.loglike``).
    space : object
        Has ``names``, ``to_natural(z) -> dict of array[n]`` and
        ``log_jacobian(z) -> array[n]`` for ``z`` of shape ``array[n, ndim]``.
    prior : Prior
        Has ``log_prob(natural) -> array[n]`` (``-inf`` outside its support).
    temper : float, optional
        Power applied to the likelihood, in (0, 1] (default 1).
    correction : callable, optional
        ``correction(z, loglike) -> array[n]``, the corrected log-likelihood before
        tempering, e.g. the control variate of :mod:`sgdstat.posterior.control_variate`
        that makes a subsample likelihood track the full one.
    """

    def __init__(
        self,
        loglike: Callable,
        space,
        prior,
        *,
        temper: float = 1.0,
        correction: Callable | None = None,
    ):
        if not 0 < temper <= 1:
            raise ValueError(f"temper must be in (0, 1], got {temper}")
        self.loglike = loglike
        self.space = space
        self.prior = prior
        self.temper = float(temper)
        self.correction = correction

    @property
    def names(self) -> tuple:
        """Parameter names in coordinate order."""
        return tuple(self.space.names)

    def prior_and_jacobian(self, z):
        """``log prior(natural(z)) + log |det d natural / d z|`` and the natural values.

        Parameters
        ----------
        z : array[n, ndim]

        Returns
        -------
        base : array[n]
            ``-inf`` outside the prior support.
        natural : dict of str to array[n]
        """
        natural = {k: np.asarray(v, dtype=float) for k, v in self.space.to_natural(z).items()}
        base = np.asarray(self.prior.log_prob(natural), dtype=float) + np.asarray(
            self.space.log_jacobian(z), dtype=float
        )
        return base, natural

    def __call__(self, z):
        """Log density of each walker.

        Parameters
        ----------
        z : array[n, ndim]

        Returns
        -------
        array[n]
            ``-inf`` outside the prior support or where the likelihood is not finite.
            Floating-point overflow far out in the tails (where proposals such as the
            Laplace t's land) is not warned about: such points get ``-inf``.
        """
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            return self._log_density(np.atleast_2d(np.asarray(z, dtype=float)))

    def _log_density(self, z):
        base, natural = self.prior_and_jacobian(z)
        out = np.full(z.shape[0], -np.inf)
        ok = np.isfinite(base)
        if np.any(ok):
            if ok.all():
                sub = {k: np.broadcast_to(v, ok.shape)[:, None] for k, v in natural.items()}
            else:
                sub = {k: np.broadcast_to(v, ok.shape)[ok][:, None] for k, v in natural.items()}
            ll = np.asarray(self.loglike(sub), dtype=float).reshape(-1)
            if self.correction is not None:
                ll = np.asarray(self.correction(z[ok], ll), dtype=float).reshape(-1)
            out[ok] = base[ok] + self.temper * ll
        out[~np.isfinite(out)] = -np.inf
        return out


ENGINES = ("auto", "compiled", "numpy")
"""How the sampler's log-likelihood is evaluated: ``"compiled"``
(:class:`sgdstat.fit.batch_kernel.BatchLoglike`, one C loop vectorised over the
walkers), ``"numpy"`` (``Likelihood.loglike`` batched over walkers in NumPy) or
``"auto"`` (compiled when a C compiler works, else NumPy with a warning)."""

def batched_loglike(likelihood, engine: str = "auto") -> Callable:
    """The log-likelihood of ``likelihood`` that :class:`LogPosterior` calls (see
    :data:`ENGINES`); both engines give the same values to rounding."""
    from sgdstat.fit.cbuild import compiled_or_none

    if engine not in ENGINES:
        raise ValueError(f"unknown posterior engine {engine!r}; expected one of {ENGINES}")
    if engine == "numpy":
        return likelihood.loglike
    from sgdstat.fit.batch_kernel import BatchLoglike

    compiled = compiled_or_none(lambda: BatchLoglike(likelihood), engine,
                                "the sampler uses the NumPy log-likelihood (slower)")
    return likelihood.loglike if compiled is None else compiled


def start_inside(space, prior, z):
    """Move a starting point onto the prior support.

    A maximum-likelihood point can lie outside the prior (e.g. a fitted ``sigma`` above
    the prior's upper end); its natural values are clipped with ``prior.clip`` to
    ``1e-6`` (relative) inside the bounds, so that the round trip through the
    unconstrained coordinates stays inside, and mapped back.

    Parameters
    ----------
    space : ParameterSpace
    prior : Prior
    z : array[d]

    Returns
    -------
    array[d]
        ``z`` itself when already inside.
    """
    z = np.asarray(z, dtype=float)
    natural = space.to_natural(z[None, :])
    if np.isfinite(prior.log_prob(natural)[0]):
        return z
    return np.asarray(space.to_unconstrained(prior.clip(natural, 1e-6)), dtype=float)[0]


def sampler_start(full, post, fit_z, fit_cov, *, engine: str = "auto"):
    """Centre and covariance of the initial walkers (and of the control variate).

    The mode of ``post``'s density with the full-data likelihood
    (:func:`sgdstat.posterior.mode.posterior_mode`, started from ``fit_z`` moved inside
    the prior by :func:`start_inside`) and its Laplace covariance; when the search does not
    converge, its best point with ``fit_cov / post.temper`` (and a message on stderr).

    Parameters
    ----------
    full : Likelihood
        All samples.
    post : LogPosterior
        Prior, Jacobian and ``temper`` of the sampled density.
    fit_z, fit_cov : array[d], array[d, d]
        Maximum-likelihood point and its Laplace covariance (full data, untempered).
    engine : str
        Derivative engine of the mode search.

    Returns
    -------
    mode : PosteriorMode
    cov : array[d, d]
    """
    from sgdstat.posterior.mode import posterior_mode

    mode = posterior_mode(full, post, start_inside(post.space, post.prior, fit_z), engine=engine)
    if mode.converged:
        return mode, mode.covariance
    print(f"[sgdstat.posterior] mode search stopped after {mode.iterations} steps without "
          "converging; walkers start from its best point with the Laplace covariance of the "
          "fit", file=sys.stderr)
    return mode, np.asarray(fit_cov, dtype=float) / post.temper


def laplace_walkers(mean, cov, nwalkers: int, log_prob_fn: Callable, seed, *, max_tries: int = 100):
    """Initial walkers drawn from the Laplace approximation, kept inside the support.

    Draws ``N(mean, cov)``; walkers with a non-finite log density are redrawn up to
    ``max_tries`` times, then pulled towards ``mean`` by halving their offset until
    finite (``mean`` itself must have a finite density).

    Parameters
    ----------
    mean : array[ndim]
        Mode (maximum-likelihood point) in unconstrained coordinates.
    cov : array[ndim, ndim]
        Laplace covariance in the same coordinates, regularised by
        :func:`~sgdstat.posterior.moves.laplace_root` so that the walkers span every
        direction (emcee rejects a linearly dependent ensemble, as a near-singular
        Laplace covariance of a weakly identified channel would give).
    nwalkers : int
    log_prob_fn : callable
        ``array[n, ndim] -> array[n]``.
    seed : int or numpy.random.Generator
    max_tries : int, optional

    Returns
    -------
    array[nwalkers, ndim]

    Raises
    ------
    ValueError
        If the log density at ``mean`` is not finite.
    """
    rng = np.random.default_rng(seed)
    mean = np.asarray(mean, dtype=float)
    if not np.isfinite(log_prob_fn(mean[None, :])[0]):
        raise ValueError("log density at the starting mode is not finite")
    root = laplace_root(cov)
    walkers = mean + rng.standard_normal((nwalkers, mean.size)) @ root.T
    bad = ~np.isfinite(log_prob_fn(walkers))
    for _ in range(max_tries):
        if not np.any(bad):
            return walkers
        walkers[bad] = mean + rng.standard_normal((int(bad.sum()), mean.size)) @ root.T
        bad = ~np.isfinite(log_prob_fn(walkers))
    while np.any(bad):
        walkers[bad] = mean + 0.5 * (walkers[bad] - mean)
        bad = ~np.isfinite(log_prob_fn(walkers))
    return walkers


@dataclass
class EnsembleResult:
    """Chain and diagnostics of one ensemble run.

    Attributes
    ----------
    names : tuple of str
    chain : array[nsteps, nwalkers, ndim]
        Raw chain in unconstrained coordinates.
    log_prob : array[nsteps, nwalkers]
    diagnostics : Diagnostics
    """

    names: tuple
    chain: np.ndarray
    log_prob: np.ndarray
    diagnostics: Diagnostics

    def kept(self) -> np.ndarray:
        """Burnt-in and thinned chain, ``array[ndraws, nwalkers, ndim]``."""
        d = self.diagnostics
        return self.chain[d.burn :: d.thin]

    def flat(self) -> np.ndarray:
        """Kept draws of all walkers, ``array[ndraws * nwalkers, ndim]``."""
        kept = self.kept()
        return kept.reshape(-1, kept.shape[-1])


def _record_seed(backend, seed):
    if hasattr(backend, "filename"):
        with backend.open("a") as f:
            f["mcmc"].attrs["sgdstat_seed"] = int(seed)


def run_ensemble(
    log_prob_fn: Callable,
    initial,
    names,
    *,
    seed: int,
    config: SamplerConfig | None = None,
    backend_path=None,
    laplace: LaplaceProposal | None = None,
) -> EnsembleResult:
    """Run emcee in chunks until converged or ``max_steps``, resuming a stored run.

    Parameters
    ----------
    log_prob_fn : callable
        Vectorised log density ``array[n, ndim] -> array[n]``.
    initial : array[nwalkers, ndim]
        Initial walkers (ignored when ``backend_path`` holds a started run).
    names : sequence of str
        Parameter names, length ``ndim``.
    seed : int
        Seed of emcee's generator (recorded in the HDF5 file; resuming with another
        seed raises ``ValueError``).
    config : SamplerConfig, optional
    backend_path : str or Path, optional
        emcee HDF5 backend file (group ``mcmc``). Without it the chain stays in memory.
    laplace : LaplaceProposal, optional
        Independence proposal of ``config.moves == "laplace"`` (required there). At
        each chunk boundary where the run goes on a copy of it is refitted to the
        second half of the chain so far (a function of the stored chain, so a resumed run
        refits it the same way). The adaptation changes less as the chain grows and is
        only made between chunks, each of which leaves the posterior invariant.

    Returns
    -------
    EnsembleResult
    """
    import emcee

    from sgdstat.posterior.hdf_backend import make_backend

    config = config or SamplerConfig()
    initial = np.asarray(initial, dtype=float)
    nwalkers, ndim = initial.shape
    if nwalkers != config.nwalkers:
        raise ValueError(f"{nwalkers} initial walkers but config.nwalkers = {config.nwalkers}")
    backend = make_backend(backend_path, seed)
    laplace = copy.copy(laplace)  # refitted between chunks; the caller's stays as given
    sampler = emcee.EnsembleSampler(
        nwalkers,
        ndim,
        log_prob_fn,
        vectorize=True,
        backend=backend,
        moves=make_moves(config.moves, laplace),
    )
    if backend.iteration == 0:
        _record_seed(backend, seed)
        state = emcee.State(initial, random_state=np.random.RandomState(seed).get_state())
        resumed = False
    else:
        state = backend.get_last_sample()
        resumed = True
    final = None  # diagnostics of the chain the loop stopped on, where it computed them
    while True:
        it = backend.iteration
        if it >= config.max_steps:
            break
        if it > 0 and it % config.chunk == 0:
            chain = backend.get_chain()
            tau = autocorr_times(chain)
            converged = False
            reason = f"chain shorter than {config.criteria.min_tau_multiple:g} tau"
            if long_enough(tau, it, config.criteria):  # only then R-hat and ESS (ArviZ)
                diag = diagnose(chain, backend.accepted / it, names, config.criteria, tau=tau)
                converged, reason = diag.converged, diag.reason
            if config.progress:
                print(
                    f"[sgdstat.posterior] step {it}/{config.max_steps} "
                    f"tau_max {np.max(tau):.1f} ({it / np.max(tau):.0f} tau) "
                    f"acceptance {np.mean(backend.accepted / it):.2f}: {reason}",
                    file=sys.stderr,
                )
            if converged:
                final = diag
                break
            gave_up = give_up_reason(tau, it, config)
            if gave_up:
                if config.progress:
                    print(f"[sgdstat.posterior] {gave_up}", file=sys.stderr)
                diag = diagnose(chain, backend.accepted / it, names, config.criteria, tau=tau)
                final = replace(diag, reason=f"{diag.reason}; {gave_up}")
                break
            if config.moves == "laplace":
                laplace.refit(chain[it // 2:].reshape(-1, chain.shape[-1]))
        nsteps = min(config.chunk - it % config.chunk, config.max_steps - it)
        # emcee checks the linear independence of the initial walkers; later chunks
        # continue a chain and are not checked again (a run must not stop mid-way)
        state = sampler.run_mcmc(
            state, nsteps, progress=False, skip_initial_state_check=resumed or it > 0
        )
        if hasattr(backend, "flush"):
            backend.flush()
    chain = backend.get_chain()
    if final is None:  # stopped at max_steps
        final = diagnose(chain, backend.accepted / backend.iteration, names, config.criteria)
    return EnsembleResult(
        names=tuple(names),
        chain=chain,
        log_prob=backend.get_log_prob(),
        diagnostics=final,
    )


def give_up_reason(tau, it: int, config: SamplerConfig) -> str:
    """Why a chain at step ``it`` with autocorrelation times ``tau`` is stopped before
    ``max_steps`` (:attr:`SamplerConfig.give_up_after`), or ``""`` to go on."""
    needed = config.criteria.min_tau_multiple * float(np.max(tau))
    if it < config.give_up_after * config.max_steps or not needed > config.max_steps:
        return ""
    return (f"stopped at step {it}: {config.criteria.min_tau_multiple:g} tau_max = "
            f"{needed:.0f} steps > max_steps {config.max_steps}")


@dataclass
class PosteriorResult:
    """Posterior of one channel (see :func:`sample_posterior`).

    Attributes
    ----------
    model, kind : str
    ensemble : EnsembleResult
        Raw chain in unconstrained coordinates and its diagnostics.
    draws : dict of str to array[nwalkers, ndraws]
        Kept draws in natural units, plus derived quantities (``K`` for SGD).
    table : pandas.DataFrame
        :func:`sgdstat.posterior.summary.posterior_table` of ``draws``.
    scale : ScaleCorrection
        Likelihood scale correction applied (n, n_eff, temper).
    n_sub : int
        Samples in the likelihood the sampler used.
    engine : str
        Log-likelihood engine used, ``"compiled"`` or ``"numpy"`` (:data:`ENGINES`).
    mode : sgdstat.posterior.mode.PosteriorMode, optional
        Mode search that centred the walkers and the control variate.
    moves : str
        Sampler moves used (:data:`~sgdstat.posterior.moves.MOVES`).
    """

    model: str
    kind: str
    ensemble: EnsembleResult
    draws: dict
    table: object
    scale: object
    n_sub: int
    engine: str = "numpy"
    mode: object = None
    moves: str = DEFAULT_MOVES

    @property
    def diagnostics(self) -> Diagnostics:
        """Diagnostics of the chain."""
        return self.ensemble.diagnostics

    def report(self) -> dict:
        """JSON-friendly summary: diagnostics, scale correction, sizes."""
        return {
            "model": self.model,
            "kind": self.kind,
            "converged": bool(self.diagnostics.converged),
            "reason": self.diagnostics.reason,
            "diagnostics": self.diagnostics.as_dict(),
            "scale": self.scale.as_dict(),
            "n_sub": int(self.n_sub),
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


def sample_posterior(
    data,
    model: str,
    kind: str,
    fit_z,
    fit_cov,
    *,
    prior_config: Mapping | None = None,
    scale: str = "power",
    n_sub_min: int = 5000,
    n_sub_max: int = 20000,
    subsample_factor: float = 10.0,
    config: SamplerConfig | None = None,
    seed: int = 0,
    backend_path=None,
    engine: str = "auto",
) -> PosteriorResult:
    """Posterior of one channel, started from its maximum-likelihood fit.

    Steps: (1) maximum-likelihood residuals of every sample give the scale correction
    (:func:`sgdstat.posterior.scale.scale_correction` on the grid indices ``i, j, k``);
    (2) the sampler's likelihood uses a stratified subsample
    (:func:`sgdstat.dataset.subsample`) of ``n_sub = clip(subsample_factor * n_eff,
    n_sub_min, n_sub_max)`` samples (at most all), whose ``count`` keeps the total weight
    equal to the full data's, so ``temper * loglike_sub`` estimates
    ``temper * loglike_full``, and a second-order control variate around ``fit_z``
    (:mod:`sgdstat.posterior.control_variate`) removes the subsampling error of the mode
    and curvature (alone it would move the mode by about ``sqrt(n_eff / n_sub)`` posterior
    standard deviations);
    (3) the mode of the sampled density in unconstrained coordinates and its Laplace
    covariance (:func:`sgdstat.posterior.mode.posterior_mode`, started from ``fit_z``
    moved inside the prior support by :func:`start_inside`) centre the control variate
    and the initial walkers (:func:`laplace_walkers`);
    (4) :func:`run_ensemble`; (5) natural draws, derived ``K`` and the summary table.

    Parameters
    ----------
    data : sgdstat.dataset.ChannelData
        All samples of the channel (native grid).
    model : {"sgd", "beckmann", "ggx"}
    kind : str
        Likelihood kind of :class:`sgdstat.fit.likelihood.Likelihood`.
    fit_z : array[d]
        Maximum-likelihood point in unconstrained coordinates (``FitResult.z``).
    fit_cov : array[d, d]
        Laplace covariance there (``FitResult.covariance``), for the full data; the
        walkers' covariance (divided by ``temper``) only when the mode search does not
        converge.
    prior_config : mapping, optional
        Prior overrides (:class:`sgdstat.posterior.priors.Prior`).
    scale : {"power", "sandwich", "none"}
    n_sub_min, n_sub_max : int
    subsample_factor : float
    config : SamplerConfig, optional
    seed : int
        Seeds the subsample, the initial walkers and emcee.
    backend_path : str or Path, optional
        HDF5 chain file (resumed when it holds a started run).
    engine : {"auto", "compiled", "numpy"}
        Log-likelihood evaluation (:data:`ENGINES`); the control variate's derivatives
        follow it (compiled fit objective, or CasADi AD of the symbolic likelihood for
        ``"numpy"``).

    Returns
    -------
    PosteriorResult
    """
    from sgdstat.dataset import subsample
    from sgdstat.fit.likelihood import Likelihood, sample_weights
    from sgdstat.posterior.control_variate import quadratic_correction
    from sgdstat.posterior.priors import Prior
    from sgdstat.posterior.scale import residual_jacobian, scale_correction
    from sgdstat.posterior.summary import add_derived, natural_draws, posterior_table

    if engine not in ENGINES:
        raise ValueError(f"unknown posterior engine {engine!r}; expected one of {ENGINES}")
    config = config or SamplerConfig()
    fit_z = np.asarray(fit_z, dtype=float)
    full = Likelihood(data, model, kind)
    space = full.space
    keep = sample_weights(data) > 0
    indices = np.column_stack([data.i, data.j, data.k])[keep]
    resid = full.residuals(space.to_natural(fit_z))
    jac = residual_jacobian(full, fit_z) if scale == "sandwich" else None
    corr = scale_correction(
        scale, resid, indices, shape=tuple(data.dims), jacobian=jac, weights=full.weight
    )
    n_sub = int(np.clip(np.ceil(subsample_factor * corr.n_eff), n_sub_min, n_sub_max))
    sub = subsample(data, min(n_sub, len(data)), seed=seed)
    like = Likelihood(sub, model, kind, space=space)
    prior = Prior(space.names, prior_config)
    derivative_engine = "symbolic" if engine == "numpy" else engine
    mode, cov = sampler_start(full, LogPosterior(None, space, prior, temper=corr.temper),
                              fit_z, fit_cov, engine=derivative_engine)
    centre = mode.z
    cv = None
    if len(sub) < len(data):
        cv = quadratic_correction(full, like, centre, cov, engine=derivative_engine)
    loglike = batched_loglike(like, engine)
    post = LogPosterior(loglike, space, prior, temper=corr.temper, correction=cv)
    init = laplace_walkers(centre, cov, config.nwalkers, post, seed,
                           max_tries=config.max_init_tries)
    ens = run_ensemble(post, init, space.names, seed=seed, config=config,
                       backend_path=backend_path, laplace=LaplaceProposal(centre, cov))
    draws = add_derived(natural_draws(space, ens.kept()), model)
    return PosteriorResult(
        model=model,
        kind=kind,
        ensemble=ens,
        draws=draws,
        table=posterior_table(draws),
        scale=corr,
        n_sub=len(sub),
        engine="numpy" if loglike == like.loglike else "compiled",
        mode=mode,
        moves=config.moves,
    )


def settings_from_config(posterior: Mapping) -> dict:
    """Keyword arguments of :func:`sample_posterior` from the workflow's ``posterior`` section.

    Parameters
    ----------
    posterior : mapping
        ``config["posterior"]`` of ``config/config.yaml``: ``subsample`` (upper end of the
        sampler's subsample), ``correction`` (``power`` or ``none``), ``nwalkers``,
        ``max_steps``, ``tau_factor`` (chain length in ``tau_max`` units), ``ess_min``
        (bulk and tail ESS minimum), ``rhat_max`` (split R-hat bound), ``priors``
        (``rho_scale``: half-normal scale of ``rho_d`` and ``rho_s``; ``F0_max``: upper
        end of ``F0``; any :class:`~sgdstat.posterior.priors.Prior` entry is passed on),
        ``engine`` (:data:`ENGINES`).

    Returns
    -------
    dict
        ``scale``, ``n_sub_max``, ``config`` (:class:`SamplerConfig`), ``prior_config``,
        ``engine``.
    """
    from sgdstat.posterior.priors import DEFAULT_PRIORS

    priors = dict(posterior.get("priors", {}))
    prior_config = {}
    if "rho_scale" in priors:
        scale = float(priors.pop("rho_scale"))
        prior_config["rho_d"] = {"dist": "halfnormal", "scale": scale}
        prior_config["rho_s"] = {"dist": "halfnormal", "scale": scale}
    if "F0_max" in priors:
        prior_config["fresnel"] = {
            **DEFAULT_PRIORS["fresnel"],
            "f0_max": float(priors.pop("F0_max")),
        }
    prior_config.update(priors)
    defaults = SamplerConfig()
    criteria = ConvergenceCriteria(
        min_tau_multiple=float(posterior.get("tau_factor", defaults.criteria.min_tau_multiple)),
        ess_min=float(posterior.get("ess_min", defaults.criteria.ess_min)),
        rhat_max=float(posterior.get("rhat_max", defaults.criteria.rhat_max)),
    )
    config = SamplerConfig(
        nwalkers=int(posterior.get("nwalkers", defaults.nwalkers)),
        max_steps=int(posterior.get("max_steps", defaults.max_steps)),
        moves=str(posterior.get("moves", defaults.moves)),
        criteria=criteria,
    )
    return {
        "scale": posterior.get("correction", "power"),
        "n_sub_max": int(posterior.get("subsample", 20000)),
        "config": config,
        "prior_config": prior_config,
        "engine": posterior.get("engine", "auto"),
    }
