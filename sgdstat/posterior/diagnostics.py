"""Convergence diagnostics of an emcee ensemble chain.

Autocorrelation times come from :func:`emcee.autocorr.integrated_time` (Goodman & Weare
2010; Sokal's automatic window, ``c = 5``); split rank-normalised R-hat and bulk/tail
ESS from ArviZ (Vehtari et al. 2021), treating each walker as a chain. Nothing here
re-implements those estimators.

Conventions: a raw chain is ``array[nsteps, nwalkers, ndim]`` (emcee's layout);
ArviZ receives ``array[nwalkers, ndraws]`` per parameter (chain, draw).
"""

from __future__ import annotations

import warnings
from dataclasses import asdict, dataclass

import numpy as np

from sgdstat.config import DEFAULTS

__all__ = ["ConvergenceCriteria", "Diagnostics", "autocorr_times", "burn_and_thin", "diagnose",
           "TAIL_QUANTILES"]

TAIL_QUANTILES = (0.05, 0.95)
"""Quantiles of the tail ESS (Vehtari et al. 2021): the smaller ESS of the two indicators."""


@dataclass(frozen=True)
class ConvergenceCriteria:
    """Thresholds of the ``converged`` flag.

    Attributes
    ----------
    min_tau_multiple : float
        Chain length must be at least this many ``tau_max`` (default 50; this,
        ``rhat_max`` and ``ess_min`` default to the schema's ``posterior`` section,
        :data:`sgdstat.config.DEFAULTS`).
    burn_tau : float
        Burn-in discarded, in units of ``tau_max`` (default 3; at least 3 enforced).
    thin_tau : float
        Thinning interval ``max(1, floor(thin_tau * tau_min))`` (default 0.5).
    rhat_max : float
        Every split R-hat must be below this (default 1.02; see docs/posterior.md for
        why not 1.01).
    ess_min : float
        Every bulk and tail ESS must exceed this (default 800).
    acceptance_range : tuple of float
        Mean acceptance fraction must lie in this range (default (0.1, 0.9)).
    """

    min_tau_multiple: float = float(DEFAULTS["posterior"]["tau_factor"])
    burn_tau: float = 3.0
    thin_tau: float = 0.5
    rhat_max: float = float(DEFAULTS["posterior"]["rhat_max"])
    ess_min: float = float(DEFAULTS["posterior"]["ess_min"])
    acceptance_range: tuple[float, float] = (0.1, 0.9)

    def __post_init__(self):
        if self.burn_tau < 3.0:
            raise ValueError("burn_tau must be at least 3 (tau_max units)")


@dataclass
class Diagnostics:
    """Diagnostics of one run.

    Attributes
    ----------
    names : tuple of str
        Parameter names, length ``ndim``.
    nsteps, nwalkers : int
        Raw chain shape.
    tau : array[ndim]
        Integrated autocorrelation time per parameter, in steps.
    burn, thin : int
        Steps discarded at the start; thinning interval.
    acceptance : array[nwalkers]
        Acceptance fraction per walker.
    rhat, ess_bulk, ess_tail : array[ndim]
        ArviZ split R-hat and bulk/tail ESS of the burnt-in, thinned chain.
    rhat_max, ess_min : float
        The R-hat bound and ESS minimum applied (:class:`ConvergenceCriteria`).
    converged : bool
        All criteria met.
    reason : str
        ``"converged"`` or the failed criteria, separated by ``"; "``.
    """

    names: tuple
    nsteps: int
    nwalkers: int
    tau: np.ndarray
    burn: int
    thin: int
    acceptance: np.ndarray
    rhat: np.ndarray
    ess_bulk: np.ndarray
    ess_tail: np.ndarray
    rhat_max: float
    ess_min: float
    converged: bool
    reason: str

    def as_dict(self) -> dict:
        """JSON-friendly dictionary (arrays as lists, per-parameter values by name)."""
        d = asdict(self)
        for key in ("tau", "rhat", "ess_bulk", "ess_tail"):
            d[key] = dict(zip(self.names, np.asarray(d[key], dtype=float).tolist(), strict=True))
        d["acceptance_mean"] = float(np.mean(self.acceptance))
        d["acceptance"] = np.asarray(self.acceptance, dtype=float).tolist()
        d["names"] = list(self.names)
        return d


def autocorr_times(chain) -> np.ndarray:
    """Integrated autocorrelation time of each parameter.

    Parameters
    ----------
    chain : array[nsteps, nwalkers, ndim]

    Returns
    -------
    array[ndim]
        ``emcee.autocorr.integrated_time`` with ``tol=0`` (no length check here: the
        caller compares the length with ``tau`` through :class:`ConvergenceCriteria`).
    """
    from emcee.autocorr import integrated_time

    return np.asarray(integrated_time(np.asarray(chain), c=5, tol=0, quiet=True), dtype=float)


def burn_and_thin(tau, nsteps: int, criteria: ConvergenceCriteria) -> tuple[int, int]:
    """Burn-in and thinning from autocorrelation times.

    Parameters
    ----------
    tau : array[ndim]
    nsteps : int
    criteria : ConvergenceCriteria

    Returns
    -------
    burn, thin : int
        ``burn = ceil(burn_tau * tau_max)`` (capped at ``nsteps // 2``) and
        ``thin = max(1, floor(thin_tau * tau_min))``. A non-finite ``tau`` (a walker
        that never moved) gives ``burn = nsteps // 2`` and ``thin`` from the finite ones.
    """
    tau = np.asarray(tau, dtype=float)
    finite = tau[np.isfinite(tau)]
    if finite.size < tau.size:  # a stuck walker: autocorrelation undefined, burn half
        return nsteps // 2, max(1, int(np.floor(criteria.thin_tau * np.min(finite, initial=2.0))))
    burn = min(int(np.ceil(criteria.burn_tau * np.max(tau))), nsteps // 2)
    thin = max(1, int(np.floor(criteria.thin_tau * np.min(tau))))
    return burn, thin


def _arviz_stats(chain_kept, names):
    import arviz as az

    posterior = {n: np.ascontiguousarray(chain_kept[:, :, i].T) for i, n in enumerate(names)}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", category=RuntimeWarning)
        # the layout is (chain, draw); a thinned chain may hold fewer draws than walkers
        # (ArviZ 0.x: "More chains ...", 1.x: "Found chain dimension to be longer ...")
        for message in ("More chains", "Found chain dimension to be longer"):
            warnings.filterwarnings("ignore", message=message, category=UserWarning)
        ds = az.convert_to_dataset(posterior)
        rhat = az.rhat(ds)
        bulk = az.ess(ds, method="bulk")
        # named: ArviZ 0.x defaults to these, 1.x to 1 - ci_prob and ci_prob (0.11, 0.89)
        tail = az.ess(ds, method="tail", prob=TAIL_QUANTILES)
    return tuple(np.array([float(s[n]) for n in names]) for s in (rhat, bulk, tail))


def long_enough(tau, nsteps: int, criteria: ConvergenceCriteria) -> bool:
    """Whether a chain of ``nsteps`` with autocorrelation times ``tau`` meets the length
    criterion (every ``tau`` finite, ``nsteps >= min_tau_multiple * tau_max``); the
    others of :func:`diagnose` are only worth computing when it does."""
    tau = np.asarray(tau, dtype=float)
    return bool(np.all(np.isfinite(tau)) and nsteps >= criteria.min_tau_multiple * np.max(tau))


def diagnose(chain, acceptance, names, criteria: ConvergenceCriteria | None = None, *,
             tau=None) -> Diagnostics:
    """Diagnose an ensemble chain.

    Parameters
    ----------
    chain : array[nsteps, nwalkers, ndim]
        Raw chain (no burn-in removed).
    acceptance : array[nwalkers]
        Acceptance fraction of each walker.
    names : sequence of str
        Parameter names, length ``ndim``.
    criteria : ConvergenceCriteria, optional
    tau : array[ndim], optional
        :func:`autocorr_times` of ``chain`` when already computed.

    Returns
    -------
    Diagnostics
        ``converged`` is true when the chain is at least ``min_tau_multiple * tau_max``
        long, every R-hat is below ``rhat_max``, every bulk and tail ESS above
        ``ess_min`` and the mean acceptance inside ``acceptance_range``; ``reason``
        lists each failed criterion with its value.
    """
    criteria = criteria or ConvergenceCriteria()
    chain = np.asarray(chain, dtype=float)
    nsteps, nwalkers, ndim = chain.shape
    names = tuple(names)
    if len(names) != ndim:
        raise ValueError(f"{len(names)} names for {ndim} parameters")
    tau = autocorr_times(chain) if tau is None else np.asarray(tau, dtype=float)
    burn, thin = burn_and_thin(tau, nsteps, criteria)
    rhat, bulk, tail = _arviz_stats(chain[burn::thin], names)
    acceptance = np.asarray(acceptance, dtype=float)
    rhat_max = float(criteria.rhat_max)

    failed = []
    if not np.all(np.isfinite(tau)):
        failed.append("autocorrelation time not finite")
    elif not long_enough(tau, nsteps, criteria):
        worst = names[int(np.argmax(tau))]
        failed.append(
            f"chain {nsteps} steps < {criteria.min_tau_multiple:g} tau_max "
            f"(tau_max {np.max(tau):.1f} for {worst})"
        )
    for label, values, bad, bound, digits in (
        ("R-hat", rhat, ~(rhat < rhat_max), f"< {rhat_max:.4g}", 4),
        ("bulk ESS", bulk, ~(bulk > criteria.ess_min), f"> {criteria.ess_min:g}", 3),
        ("tail ESS", tail, ~(tail > criteria.ess_min), f"> {criteria.ess_min:g}", 3),
    ):
        if np.any(bad):
            items = ", ".join(
                f"{n}={v:.{digits}g}" for n, v, b in zip(names, values, bad, strict=True) if b
            )
            failed.append(f"{label} {items} (needs {bound})")
    lo, hi = criteria.acceptance_range
    acc = float(np.mean(acceptance))
    if not lo <= acc <= hi:
        failed.append(f"acceptance {acc:.3f} outside [{lo}, {hi}]")
    return Diagnostics(
        names=names,
        nsteps=nsteps,
        nwalkers=nwalkers,
        tau=tau,
        burn=burn,
        thin=thin,
        acceptance=acceptance,
        rhat=rhat,
        ess_bulk=bulk,
        ess_tail=tail,
        rhat_max=rhat_max,
        ess_min=float(criteria.ess_min),
        converged=not failed,
        reason="; ".join(failed) if failed else "converged",
    )
