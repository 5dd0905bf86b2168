"""Simulation-based calibration (Talts, Betancourt, Simpson, Vehtari & Gelman 2018).

For replications ``r = 1..R``: draw ``theta_r`` from the prior, simulate data from
``theta_r``, sample the posterior, and record per parameter

* the rank ``#{l : theta_l < theta_r}`` among ``L`` posterior draws taken far apart in
  the chain (uniform on ``{0, ..., L}`` when the posterior is exact);
* whether ``theta_r`` falls in the central ``level`` (default 90%) posterior interval.

Uniformity of the ranks is tested with a chi-square test on ``nbins`` equal groups of
rank values (``nbins`` must divide ``L + 1``); coverage is compared with the
``Binomial(R, level)`` law of an exact posterior.

The BRDF replication (:func:`brdf_replication`) draws SGD/Beckmann/GGX and noise
parameters from a :class:`~sgdstat.posterior.priors.Prior`, evaluates the noise-free
model on a reduced MERL grid with the synthetic generator
(:func:`sgdstat.synth.synthesize`, ``NoiseModel(kind="none")``), adds the likelihood's own
noise in its transformed space (``T(y) = T(f) + sigma * eps``, ``eps ~ N(0, 1)``) and
optionally a structured misfit (a field of the law of :mod:`sgdstat.posterior.misfit`,
proportional to ``T(f)``), fits the maximum likelihood and samples the posterior with
the workflow's own builder, :func:`sgdstat.posterior.sampler.sample_posterior`: SBC
checks the code that ships, not a sibling of it.

Statistics are plain functions; :func:`write_report` only renders (CSV, markdown,
rank-histogram PNG with matplotlib's Agg backend).
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from sgdstat.config import DEFAULTS

_log = logging.getLogger(__name__)

__all__ = [
    "SBCResult",
    "sbc_rank",
    "rank_chi2",
    "interval_covers",
    "binomial_band",
    "run_sbc",
    "BRDFSimulation",
    "SBC_PRIORS",
    "VARIANTS",
    "brdf_replication",
    "run_variant",
    "write_report",
]


def sbc_rank(truth, draws) -> np.ndarray:
    """Rank of the true value among posterior draws.

    Parameters
    ----------
    truth : array[d]
    draws : array[L, d]

    Returns
    -------
    array[d] of int
        ``#{l : draws[l] < truth}``, in ``0..L``.
    """
    return np.sum(np.asarray(draws) < np.asarray(truth)[None, :], axis=0).astype(int)


def rank_chi2(ranks, L: int, nbins: int) -> tuple[float, float]:
    """Chi-square test of rank uniformity.

    Parameters
    ----------
    ranks : array[R] of int
        Ranks in ``0..L`` of one parameter over ``R`` replications.
    L : int
        Number of posterior draws per replication.
    nbins : int
        Number of equal groups of rank values; must divide ``L + 1``.

    Returns
    -------
    chi2, pvalue : float
        Pearson statistic and its p-value with ``nbins - 1`` degrees of freedom.
    """
    if (L + 1) % nbins:
        raise ValueError(f"nbins = {nbins} must divide L + 1 = {L + 1}")
    counts = np.bincount(np.asarray(ranks, dtype=int) // ((L + 1) // nbins), minlength=nbins)
    res = stats.chisquare(counts)
    return float(res.statistic), float(res.pvalue)


def interval_covers(truth, draws, level: float = 0.9) -> np.ndarray:
    """Whether the central ``level`` posterior interval contains the truth.

    Parameters
    ----------
    truth : array[d]
    draws : array[m, d]
    level : float

    Returns
    -------
    array[d] of bool
    """
    lo, hi = np.quantile(np.asarray(draws), [(1 - level) / 2, (1 + level) / 2], axis=0)
    truth = np.asarray(truth)
    return (truth >= lo) & (truth <= hi)


def binomial_band(n: int, level: float, alpha: float) -> tuple[float, float]:
    """Central ``1 - alpha`` range of the coverage fraction of an exact posterior.

    Parameters
    ----------
    n : int
        Replications.
    level : float
        Nominal coverage.
    alpha : float
        Two-sided probability left outside.

    Returns
    -------
    low, high : float
        Fractions ``k / n`` with ``k`` the ``alpha/2`` and ``1 - alpha/2`` quantiles of
        ``Binomial(n, level)``.
    """
    b = stats.binom(n, level)
    return float(b.ppf(alpha / 2) / n), float(b.ppf(1 - alpha / 2) / n)


@dataclass
class SBCResult:
    """Outcome of :func:`run_sbc`.

    Attributes
    ----------
    names : tuple of str
    L : int
        Posterior draws per rank.
    level : float
        Nominal interval coverage.
    ranks : pandas.DataFrame
        One row per replication: ``rep``, ``seed``, the rank of each parameter, the
        coverage flag ``cover_<name>`` and any per-replication info (``converged``, ...).
    """

    names: tuple
    L: int
    level: float
    ranks: pd.DataFrame
    meta: dict = field(default_factory=dict)

    def table(self, nbins: int) -> pd.DataFrame:
        """Per-parameter chi-square statistic, p-value and coverage.

        Parameters
        ----------
        nbins : int
            Rank groups of the chi-square test (divides ``L + 1``).

        Returns
        -------
        pandas.DataFrame
            Index: parameter; columns ``chi2``, ``pvalue``, ``coverage``,
            ``coverage_low``, ``coverage_high`` (the 99% binomial band of an exact
            posterior), ``nreps``.
        """
        n = len(self.ranks)
        lo, hi = binomial_band(n, self.level, 0.01)
        rows = {}
        for name in self.names:
            chi2, p = rank_chi2(self.ranks[name].to_numpy(), self.L, nbins)
            cov = float(self.ranks[f"cover_{name}"].mean())
            rows[name] = {
                "chi2": chi2,
                "pvalue": p,
                "coverage": cov,
                "coverage_low": lo,
                "coverage_high": hi,
                "nreps": n,
            }
        out = pd.DataFrame.from_dict(rows, orient="index")
        out.index.name = "parameter"
        return out


def run_sbc(
    replicate: Callable,
    prior,
    nreps: int,
    *,
    L: int = 99,
    level: float = 0.9,
    seed: int = 0,
    progress: bool = True,
    reference: Mapping | None = None,
) -> SBCResult:
    """Run simulation-based calibration.

    Parameters
    ----------
    replicate : callable
        ``replicate(truth, seed) -> (draws, info)`` with ``truth`` a dict of floats
        (one prior draw), ``draws`` an ``array[m, d]`` of posterior draws in
        ``prior.names`` order (``m >= L``, spaced so that they are close to independent)
        and ``info`` a dict of scalars recorded with the replication.
    prior : Prior
        Source of the true parameters (``names``, ``sample(size, seed)``).
    nreps : int
    L : int, optional
        Draws used for each rank (default 99, so ranks take 100 values).
    level : float, optional
        Nominal central interval probability (default 0.9).
    seed : int, optional
        Seed of the prior draws and of the per-replication seeds.
    progress : bool, optional
        Log one line per replication at INFO (``sgdstat.posterior.sbc``).
    reference : mapping, optional
        ``{name: info_key}``: rank and cover ``name`` against ``info[info_key]`` instead
        of its prior draw (a pseudo-true value under a misspecified likelihood).

    Returns
    -------
    SBCResult
    """
    names = tuple(prior.names)
    ss = np.random.SeedSequence(seed)
    prior_seed, rep_seed, pick_seed = ss.spawn(3)
    truths = prior.sample(nreps, seed=np.random.default_rng(prior_seed))
    rep_seeds = np.random.default_rng(rep_seed).integers(0, 2**31 - 1, nreps)
    pick = np.random.default_rng(pick_seed)
    rows = []
    for r in range(nreps):
        truth = {n: float(truths[n][r]) for n in names}
        draws, info = replicate(truth, int(rep_seeds[r]))
        draws = np.asarray(draws, dtype=float)
        if draws.shape[0] < L or draws.shape[1] != len(names):
            raise ValueError(
                f"replicate returned draws of shape {draws.shape}, need (>= {L}, {len(names)})"
            )
        chosen = draws[np.sort(pick.choice(draws.shape[0], size=L, replace=False))]
        ref = {n: info[k] for n, k in (reference or {}).items()}
        t = np.array([ref.get(n, truth[n]) for n in names])
        rank = sbc_rank(t, chosen)
        cover = interval_covers(t, draws, level)
        row = {"rep": r, "seed": int(rep_seeds[r])}
        row.update({n: int(v) for n, v in zip(names, rank, strict=True)})
        row.update({f"cover_{n}": bool(c) for n, c in zip(names, cover, strict=True)})
        row.update({f"true_{n}": float(v) for n, v in zip(names, t, strict=True)})
        row.update(info)
        rows.append(row)
        if progress:
            _log.info("replication %d/%d %s", r + 1, nreps, info)
    return SBCResult(names=names, L=L, level=level, ranks=pd.DataFrame(rows))


@dataclass(frozen=True)
class BRDFSimulation:
    """Settings of one BRDF SBC replication.

    Attributes
    ----------
    model : str
        A registered model (:mod:`sgdstat.models.registry`).
    kind : str
        Likelihood kind (``"gaussian_cbrt"`` or ``"gaussian_log"``; Gaussian noise in
        the transformed space is simulated).
    dims : tuple of int
        Reduced MERL grid ``(n_theta_h, n_theta_d, n_phi_d)``.
    grazing_cut_deg : float
        Cut of :meth:`sgdstat.dataset.Material.channel`.
    misfit : float
        Structured misfit (0: none): a field of the misfit law of
        :mod:`sgdstat.posterior.misfit` with a sd of ``misfit`` times the root mean square
        of the transformed model values, with correlation lengths drawn per replication
        as fractions of the axes from ``misfit_lengths``, added to the iid noise.
    misfit_lengths : tuple of 3 (low, high) pairs
        Log-uniform ranges of ``L_a / n_a`` along ``theta_h, theta_d, phi_d``.
    scale : {"sandwich", "temper", "none"}
        Honest-scale method of the posterior.
    n_sub : int
        Subsample of the posterior's likelihood (0: all samples, no control variate).
    nsteps, burn : int
        Fixed chain length and burn-in of each replication (steps), run in chunks of
        ``SamplerConfig.chunk`` (500) steps, between which the ``"laplace"`` proposal is
        refitted as in the workflow.
    nwalkers : int
    moves : str
        Sampler moves (:data:`sgdstat.posterior.moves.MOVES`).

    The defaults of the fields that the configuration sets are the schema's
    (:data:`sgdstat.config.DEFAULTS`: ``model``, ``kind`` and ``dims`` from ``sbc``, the
    cut from ``data``, ``scale``, ``nwalkers`` and ``moves`` from ``posterior``).
    """

    model: str = DEFAULTS["sbc"]["model"]
    kind: str = DEFAULTS["sbc"]["likelihood"]
    dims: tuple = DEFAULTS["sbc"]["grid"]
    grazing_cut_deg: float = DEFAULTS["data"]["grazing_cut_deg"]
    misfit: float = 0.0
    misfit_lengths: tuple = ((0.08, 0.3), (0.08, 0.3), (1.0, 3.0))
    scale: str = DEFAULTS["posterior"]["scale"]
    n_sub: int = 0
    nsteps: int = 2000
    burn: int = 500
    nwalkers: int = DEFAULTS["posterior"]["nwalkers"]
    moves: str = DEFAULTS["posterior"]["moves"]


def _simulate_channel(sim: BRDFSimulation, truth: Mapping, rng: np.random.Generator):
    """One simulated channel and the pseudo-true noise scale.

    ``T(y) = T(f) + sigma * eps + a * u``, with ``eps`` iid normal
    (:meth:`sgdstat.synth.NoiseModel.perturb` for the cube-root kind), ``u`` a standardised
    misfit field (:func:`sgdstat.posterior.misfit.simulate_field`) and ``a`` the
    ``misfit`` fraction of the root mean square of ``T(f)``.

    Returns
    -------
    data : sgdstat.dataset.ChannelData
    sigma_ref : float
        The root mean square of ``misfit * T(f) * u + sigma * eps`` over the samples'
        expectation: what the iid likelihood's ``sigma`` estimates.
    """
    from sgdstat.fit.likelihood import transform
    from sgdstat.posterior.misfit import simulate_field
    from sgdstat.synth import NoiseModel, synthesize

    if sim.kind not in ("gaussian_cbrt", "gaussian_log"):
        raise ValueError(f"SBC simulates Gaussian kinds only, got {sim.kind!r}")
    model_params = {k: v for k, v in truth.items() if k != "sigma"}
    clean = synthesize(sim.model, model_params, dims=tuple(sim.dims),
                       noise=NoiseModel(kind="none"), seed=int(rng.integers(2**31)))
    data = clean.channel(0, grazing_cut_deg=sim.grazing_cut_deg)
    t = transform(sim.kind, data.value, data.cos_i)
    field = None
    sigma_ref = float(truth["sigma"])
    if sim.misfit > 0:
        lengths = [n * float(np.exp(rng.uniform(np.log(lo), np.log(hi))))
                   for n, (lo, hi) in zip(sim.dims, sim.misfit_lengths, strict=True)]
        u = simulate_field(tuple(sim.dims), lengths, rng)[(data.i, data.j, data.k)]
        amplitude = sim.misfit * float(np.sqrt(np.mean(t**2)))
        field = amplitude * u
        sigma_ref = float(np.hypot(truth["sigma"], amplitude))
    if sim.kind == "gaussian_cbrt":  # the synthetic generator's noise of that likelihood
        value = NoiseModel(kind="gaussian-cbrt", sigma=float(truth["sigma"])).perturb(
            data.value, rng, field)
    else:
        noise = truth["sigma"] * rng.standard_normal(len(data))
        value = _inverse(sim.kind, t + noise + (0.0 if field is None else field), data.cos_i)
    return data.take(np.arange(len(data)), value=value), sigma_ref


def _inverse(kind, t, cos_i):
    """Inverse of :func:`sgdstat.fit.likelihood.transform`."""
    return np.expm1(t) / cos_i if kind == "gaussian_log" else t**3


def brdf_replication(sim: BRDFSimulation, prior_config: Mapping) -> Callable:
    """Build the ``replicate`` callable of :func:`run_sbc` for a BRDF model.

    Each replication simulates a channel (:func:`_simulate_channel`), fits it by maximum
    likelihood (:func:`sgdstat.fit.mle.fit_channel`, all samples, the default multi-start
    design) and samples the posterior with the workflow's own builder
    (:func:`sgdstat.posterior.sampler.sample_posterior`: honest scale, subsample and
    control variate, start, moves, restarts and exactness check), for a fixed number of
    steps.

    Parameters
    ----------
    sim : BRDFSimulation
    prior_config : mapping
        Prior of :class:`~sgdstat.posterior.priors.Prior`; the same prior generates and
        analyses the data.

    Returns
    -------
    callable
        ``replicate(truth, seed) -> (draws array[m, d], info dict)``; ``info`` holds
        ``sigma_ref`` (the pseudo-true ``sigma`` under a misfit), the run's ``n_eff``,
        ``acceptance``, ``tau_max``, ``rhat_max``, the exactness ``exact_sd`` and the
        number of parameters pinned on a bound.
    """
    from sgdstat.fit.mle import fit_channel
    from sgdstat.posterior.diagnostics import ConvergenceCriteria
    from sgdstat.posterior.ensemble import SamplerConfig
    from sgdstat.posterior.sampler import sample_posterior

    # fixed length (never stopped as converged or given up), in chunks of the
    # sampler's default length, between which the laplace proposal is refitted as in
    # the workflow
    cfg = SamplerConfig(
        nwalkers=sim.nwalkers,
        chunk=min(SamplerConfig.chunk, sim.nsteps),
        max_steps=sim.nsteps,
        moves=sim.moves,
        progress=False,
        give_up_after=1.0,
        criteria=ConvergenceCriteria(min_tau_multiple=np.inf, ess_min=0.0),
    )

    def replicate(truth, seed):
        rng = np.random.default_rng(seed)
        data, sigma_ref = _simulate_channel(sim, truth, rng)
        fit = fit_channel(data, sim.model, sim.kind, subsample=None)
        res = sample_posterior(data, sim.model, sim.kind, fit.params, prior_config=prior_config,
                               scale=sim.scale, n_sub=sim.n_sub, config=cfg, seed=seed)
        d = res.ensemble.diagnostics
        kept = res.ensemble.chain[sim.burn :: d.thin]
        nat = res.coords.to_natural(kept.reshape(-1, kept.shape[-1]))
        draws = np.column_stack([np.asarray(nat[n]).reshape(-1) for n in res.coords.space.names])
        info = {
            "sigma_ref": sigma_ref,
            "n_eff": float(res.scale.n_eff),
            "acceptance": float(np.mean(d.acceptance)),
            "tau_max": float(np.max(d.tau)),
            "rhat_max": float(np.max(d.rhat)),
            "exact_sd": float(res.exactness.sd),
            "pinned": len(res.scale.pinned),
        }
        return draws, info

    return replicate


SBC_PRIORS = {
    "rho_d": {"dist": "uniform", "low": 0.02, "high": 0.5},
    "rho_s": {"dist": "uniform", "low": 0.2, "high": 2.0},
    "alpha": {"dist": "loguniform", "low": 0.05, "high": 0.5},
    "m": {"dist": "loguniform", "low": 0.05, "high": 0.5},
    "p": {"dist": "uniform", "low": 0.0, "high": 1.5},
    "sigma": {"dist": "loguniform", "low": 0.005, "high": 0.05},
    "fresnel": {"f0_max": 1.0, "f_normal_min": 0.0},
}
"""Prior of the SBC runs: narrower than :data:`~sgdstat.posterior.priors.DEFAULT_PRIORS`
so that every simulated material has a visible, resolvable lobe on a reduced grid (SBC is
valid for any proper prior as long as the same one simulates and analyses)."""

VARIANTS = {
    "iid": {"misfit": 0.0, "scale": "sandwich"},
    "misfit": {"misfit": 0.03, "scale": "sandwich"},
    "misfit_subsample": {"misfit": 0.03, "scale": "sandwich",
                         "n_sub": DEFAULTS["posterior"]["subsample"]},
    "misfit_temper": {"misfit": 0.03, "scale": "temper"},
    "misfit_none": {"misfit": 0.03, "scale": "none"},
}
"""The SBC runs of the workflow, all with the default honest scale unless named: iid noise;
structured misfit (a relative model error of 3% of the cube-root value, correlated over
8-30% of the ``theta`` axes and along all of ``phi_d``, as in the stand-ins' residuals)
on top of it, with all samples, with the default run's subsample of 4,000 and its
control variate, with the scalar temper instead of the sandwich, and with no
correction."""


def run_variant(
    variant: str,
    *,
    replications: int,
    grid,
    seed: int,
    model: str = DEFAULTS["sbc"]["model"],
    kind: str = DEFAULTS["sbc"]["likelihood"],
    nsteps: int = 2000,
    burn: int = 500,
    L: int = 99,
    progress: bool = True,
    overrides: Mapping | None = None,
) -> SBCResult:
    """One SBC variant of :data:`VARIANTS` with :data:`SBC_PRIORS`.

    Parameters
    ----------
    variant : str
        Key of :data:`VARIANTS`.
    replications : int
    grid : sequence of 3 int
        Reduced MERL grid.
    seed : int
    model, kind : str
        Model and Gaussian likelihood kind.
    nsteps, burn : int
        Fixed chain length and burn-in per replication.
    L : int
        Draws per rank.
    progress : bool
    overrides : mapping, optional
        :class:`BRDFSimulation` fields replacing those of the variant.

    Returns
    -------
    SBCResult
        With a misfit the rank and coverage of ``sigma`` use ``sigma_ref``.
    """
    from sgdstat.fit.transforms import parameter_space
    from sgdstat.posterior.priors import Prior

    if variant not in VARIANTS:
        raise ValueError(f"unknown SBC variant {variant!r}; expected one of {sorted(VARIANTS)}")
    sim = BRDFSimulation(
        model=model,
        kind=kind,
        dims=tuple(int(g) for g in grid),
        nsteps=nsteps,
        burn=burn,
        **{**VARIANTS[variant], **dict(overrides or {})},
    )
    prior = Prior(parameter_space(model, kind).names, SBC_PRIORS)
    result = run_sbc(
        brdf_replication(sim, SBC_PRIORS),
        prior,
        replications,
        L=L,
        seed=seed,
        progress=progress,
        reference={"sigma": "sigma_ref"} if sim.misfit > 0 else None,
    )
    result.meta = {"variant": variant, **{k: getattr(sim, k) for k in sim.__dataclass_fields__}}
    return result


def write_report(result: SBCResult, outdir, *, nbins: int, title: str = "SBC") -> dict:
    """Write the SBC report: ranks CSV, summary CSV, markdown and a rank histogram.

    Parameters
    ----------
    result : SBCResult
    outdir : str or Path
        Created if missing. Files: ``ranks.csv``, ``summary.csv``, ``report.md``,
        ``ranks.png``.
    nbins : int
        Histogram bins and chi-square groups (divides ``L + 1``).
    title : str, optional

    Returns
    -------
    dict
        Paths of the written files by kind.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    summary = result.table(nbins)
    paths = {
        "ranks": outdir / "ranks.csv",
        "summary": outdir / "summary.csv",
        "markdown": outdir / "report.md",
        "plot": outdir / "ranks.png",
    }
    result.ranks.to_csv(paths["ranks"], index=False)
    summary.to_csv(paths["summary"])

    n = len(result.ranks)
    ncol = min(4, len(result.names))
    nrow = -(-len(result.names) // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(3 * ncol, 2.4 * nrow), squeeze=False)
    expected = n / nbins
    lo, hi = stats.binom(n, 1 / nbins).ppf([0.005, 0.995])
    for ax, name in zip(axes.flat, result.names, strict=False):
        ax.hist(result.ranks[name], bins=np.linspace(0, result.L + 1, nbins + 1), color="0.6")
        ax.axhspan(lo, hi, color="C0", alpha=0.2, lw=0)
        ax.axhline(expected, color="C0", lw=1)
        ax.set_title(f"{name}  p={summary.loc[name, 'pvalue']:.2f}", fontsize=9)
        ax.set_xlabel("rank")
    for ax in list(axes.flat)[len(result.names) :]:
        ax.set_visible(False)
    fig.suptitle(f"{title}: {n} replications, L = {result.L} (band: 99% binomial)", fontsize=10)
    fig.tight_layout()
    fig.savefig(paths["plot"], dpi=110)
    plt.close(fig)

    lines = [
        f"# {title}",
        "",
        f"{n} replications, L = {result.L} posterior draws per rank, "
        f"{nbins} rank bins, nominal interval {result.level:.0%}.",
        "",
    ]
    if result.meta:
        lines += ["Settings: `" + json.dumps(result.meta, default=str) + "`", ""]
    lines += [
        "| parameter | chi2 | p-value | coverage | 99% band (exact posterior) |",
        "| --- | --- | --- | --- | --- |",
    ]
    for name, row in summary.iterrows():
        lines.append(
            f"| {name} | {row.chi2:.2f} | {row.pvalue:.3f} | {row.coverage:.3f} | "
            f"[{row.coverage_low:.3f}, {row.coverage_high:.3f}] |"
        )
    lines += ["", "![rank histograms](ranks.png)", ""]
    paths["markdown"].write_text("\n".join(lines))
    return {k: str(v) for k, v in paths.items()}
