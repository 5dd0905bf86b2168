"""Chunked emcee runs until converged, with resume, adaptive proposals and restarts.

:func:`run_ensemble` runs emcee (``vectorize=True``) in chunks of ``chunk`` steps until,
at a chunk boundary, the chain passes every criterion of
:func:`sgdstat.posterior.diagnostics.diagnose` (at least ``min_tau_multiple * tau_max``
long in emcee's integrated autocorrelation time, split R-hat, bulk/tail ESS,
acceptance) or ``max_steps`` is reached. Chains go to an emcee HDF5 backend
(:mod:`sgdstat.posterior.hdf_backend`) when a path is given, written once per chunk. The
file stores the generator state of its last step and every decision (stop, proposal
refit, restart) is a function of the stored chain at a chunk boundary, so an interrupted
run resumed with the same arguments ends with the same chain as an uninterrupted one
(tested).

**Split ensembles are restarted.** An ensemble sampler can leave a few walkers stranded
in a region of low density (a side mode, a plateau of a logistic transform) while the
others mix; R-hat then stays high until ``max_steps``. At a chunk boundary where R-hat
fails, walkers whose mean log density over the second half of the chain lies more than
:data:`STRAND_NATS` below the ensemble's median are *stranded*; they are moved onto the
last positions of randomly chosen other walkers, each offset by a small multiple
(:data:`RESTART_JITTER`) of the ensemble's spread, the stored chain is discarded (it
was not a sample of the posterior) and sampling starts again, at most
``max_restarts`` times (recorded as ``restarts`` in the diagnostics).
"""

from __future__ import annotations

import copy
import logging
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields, replace

import numpy as np

from sgdstat.config import DEFAULTS
from sgdstat.posterior.diagnostics import (
    ConvergenceCriteria,
    Diagnostics,
    autocorr_times,
    diagnose,
    long_enough,
)
from sgdstat.posterior.hdf_backend import make_backend, read_attrs, write_attrs
from sgdstat.posterior.moves import DEFAULT_MOVES, LaplaceProposal, laplace_root, make_moves

_log = logging.getLogger(__name__)

__all__ = [
    "STRAND_NATS",
    "RESTART_JITTER",
    "SamplerConfig",
    "laplace_walkers",
    "stranded_walkers",
    "EnsembleResult",
    "run_ensemble",
    "give_up_reason",
]

STRAND_NATS = 10.0
"""A walker whose mean log density is this far below the ensemble's median is stranded
(the log density of a d-parameter posterior spreads by about ``sqrt(d / 2)`` nats)."""

RESTART_JITTER = 0.05
"""Offset of a restarted walker from the walker it is moved onto, in units of the
ensemble's standard deviation per coordinate."""


@dataclass(frozen=True)
class SamplerConfig:
    """Settings of :func:`run_ensemble`.

    Attributes
    ----------
    nwalkers : int
        Number of walkers (default 32; must exceed ``2 * ndim``; this, ``max_steps`` and
        ``moves`` default to the schema's ``posterior`` section,
        :data:`sgdstat.config.DEFAULTS`).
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
        Log a line per chunk at INFO to ``sgdstat.posterior.ensemble`` (default True).
    max_init_tries : int
        Redraws of initial walkers outside the support before shrinking (default 100).
    give_up_after : float
        Fraction of ``max_steps`` (default 0.25) from which a chain is stopped, not
        converged, at a chunk boundary where ``min_tau_multiple * tau_max`` already
        exceeds ``max_steps``: the length criterion cannot be met in time, because the
        ``tau`` estimate of a slowly mixing chain grows with its length. 1 disables it.
    max_restarts : int
        Restarts of a split ensemble (module docstring; default 2, 0 disables them).
    criteria : ConvergenceCriteria
        Stopping and ``converged`` thresholds.
    """

    nwalkers: int = DEFAULTS["posterior"]["nwalkers"]
    chunk: int = 500
    max_steps: int = DEFAULTS["posterior"]["max_steps"]
    moves: str = DEFAULT_MOVES
    progress: bool = True
    max_init_tries: int = 100
    give_up_after: float = 0.25
    max_restarts: int = 2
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


def stranded_walkers(log_prob) -> np.ndarray:
    """Walkers stranded below the ensemble (module docstring).

    Parameters
    ----------
    log_prob : array[nsteps, nwalkers]
        Log density of the chain so far; its second half is used.

    Returns
    -------
    array[nwalkers] of bool
        True for walkers whose mean log density is more than :data:`STRAND_NATS` below
        the median walker's (never more than half of the walkers).
    """
    lp = np.asarray(log_prob, dtype=float)
    means = np.mean(lp[lp.shape[0] // 2:], axis=0)
    low = means < np.median(means) - STRAND_NATS
    return low if low.sum() < lp.shape[1] / 2 else np.zeros_like(low)


def _restart_state(chain, stranded, seed: int, restart: int):
    """Last positions with the stranded walkers moved onto others (jittered)."""
    rng = np.random.default_rng([int(seed), int(restart)])
    last = np.array(chain[-1], dtype=float)
    good = np.flatnonzero(~stranded)
    spread = np.std(last[good], axis=0)
    donors = rng.choice(good, size=int(stranded.sum()))
    last[stranded] = last[donors] + RESTART_JITTER * spread * rng.standard_normal(
        (donors.size, last.shape[1]))
    return last


@dataclass
class EnsembleResult:
    """Chain and diagnostics of one ensemble run.

    Attributes
    ----------
    names : tuple of str
    chain : array[nsteps, nwalkers, ndim]
        Raw chain in unconstrained coordinates (after the last restart).
    log_prob : array[nsteps, nwalkers]
    diagnostics : Diagnostics
    restarts : int
        Restarts of a split ensemble before this chain.
    """

    names: tuple
    chain: np.ndarray
    log_prob: np.ndarray
    diagnostics: Diagnostics
    restarts: int = 0

    def kept(self) -> np.ndarray:
        """Burnt-in and thinned chain, ``array[ndraws, nwalkers, ndim]``."""
        d = self.diagnostics
        return self.chain[d.burn :: d.thin]

    def flat(self) -> np.ndarray:
        """Kept draws of all walkers, ``array[ndraws * nwalkers, ndim]``."""
        kept = self.kept()
        return kept.reshape(-1, kept.shape[-1])


def run_ensemble(
    log_prob_fn: Callable,
    initial,
    names,
    *,
    seed: int,
    config: SamplerConfig | None = None,
    backend_path=None,
    group: str = "mcmc",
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
        emcee HDF5 backend file. Without it the chain stays in memory.
    group : str
        HDF5 group of the run in that file.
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

    config = config or SamplerConfig()
    initial = np.asarray(initial, dtype=float)
    nwalkers, ndim = initial.shape
    if nwalkers != config.nwalkers:
        raise ValueError(f"{nwalkers} initial walkers but config.nwalkers = {config.nwalkers}")
    backend = make_backend(backend_path, seed, group)
    proposal = laplace

    def new_sampler():
        # the proposal is refitted between chunks on a copy: the caller's stays as given,
        # and a restart starts again from it (as a run resumed after the restart does)
        fresh = copy.copy(proposal)
        return fresh, emcee.EnsembleSampler(nwalkers, ndim, log_prob_fn, vectorize=True,
                                            backend=backend,
                                            moves=make_moves(config.moves, fresh))

    laplace, sampler = new_sampler()
    if backend.iteration == 0:
        write_attrs(backend, seed=int(seed), restarts=0)
        state = emcee.State(initial, random_state=np.random.RandomState(seed).get_state())
        resumed = False
    else:
        state = backend.get_last_sample()
        resumed = True
    restarts = int(read_attrs(backend).get("sgdstat_restarts", 0))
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
                _log.info("step %d/%d tau_max %.1f (%.0f tau) acceptance %.2f: %s", it,
                          config.max_steps, np.max(tau), it / np.max(tau),
                          np.mean(backend.accepted / it), reason)
            if converged:
                final = diag
                break
            stranded = stranded_walkers(backend.get_log_prob())
            if restarts < config.max_restarts and stranded.any():
                restarts += 1
                if config.progress:
                    _log.info("restart %d: %d stranded walker(s) moved onto the others",
                              restarts, int(stranded.sum()))
                start = _restart_state(chain, stranded, seed, restarts)
                backend.reset(nwalkers, ndim)
                write_attrs(backend, seed=int(seed), restarts=restarts)
                laplace, sampler = new_sampler()
                state = emcee.State(start, random_state=np.random.RandomState(
                    [int(seed), restarts]).get_state())
                resumed = True  # duplicated walkers: skip emcee's independence check
                continue
            gave_up = give_up_reason(tau, it, config)
            if gave_up:
                if config.progress:
                    _log.info("%s", gave_up)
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
        restarts=restarts,
    )


def give_up_reason(tau, it: int, config: SamplerConfig) -> str:
    """Why a chain at step ``it`` with autocorrelation times ``tau`` is stopped before
    ``max_steps`` (:attr:`SamplerConfig.give_up_after`), or ``""`` to go on."""
    needed = config.criteria.min_tau_multiple * float(np.max(tau))
    if it < config.give_up_after * config.max_steps or not needed > config.max_steps:
        return ""
    return (f"stopped at step {it}: {config.criteria.min_tau_multiple:g} tau_max = "
            f"{needed:.0f} steps > max_steps {config.max_steps}")
