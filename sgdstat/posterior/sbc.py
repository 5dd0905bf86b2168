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
noise in its transformed space (``T(y) = T(f) + sigma * eps``, ``eps ~ N(0, 1)``, so the
assumed and the simulating noise are the same model) and optionally a spatially
correlated component from :func:`sgdstat.synth.gaussian_random_field` over the three
grid axes (``corr_axes = 2``: over ``(theta_h, theta_d)`` only, shared by the ``phi_d``
of a bin), fits the maximum likelihood, and samples the
posterior started as the workflow's sampler is (:func:`sgdstat.posterior.sampler.sampler_start`:
the mode of the sampled density and its Laplace covariance), with or without the
power-posterior correction (:mod:`sgdstat.posterior.scale`).

Statistics are plain functions; :func:`write_report` only renders (CSV, markdown,
rank-histogram PNG with matplotlib's Agg backend).
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from sgdstat.posterior.moves import DEFAULT_MOVES, LaplaceProposal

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
    "mle_fit",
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
        Print one line per replication to stderr.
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
            print(f"[sgdstat.sbc] replication {r + 1}/{nreps} {info}", file=sys.stderr)
    return SBCResult(names=names, L=L, level=level, ranks=pd.DataFrame(rows))


@dataclass(frozen=True)
class BRDFSimulation:
    """Settings of one BRDF SBC replication.

    Attributes
    ----------
    model : {"sgd", "beckmann", "ggx"}
    kind : str
        Likelihood kind (``"gaussian_cbrt"`` or ``"gaussian_log"``; Gaussian noise in
        the transformed space is simulated).
    dims : tuple of int
        Reduced MERL grid ``(n_theta_h, n_theta_d, n_phi_d)``.
    grazing_cut_deg : float
        Cut of :meth:`sgdstat.dataset.Material.channel`.
    corr_sigma : float
        Standard deviation of the correlated component, in transformed units
        (0: none).
    corr_length : float
        Its correlation length in bins.
    corr_axes : int
        Grid axes the correlated field spans: 3 (``theta_h, theta_d, phi_d``) or 2
        (``theta_h, theta_d``, constant along ``phi_d``: every ``phi_d`` bin of a
        ``(theta_h, theta_d)`` cell shares one value).
    scale : {"none", "power"}
        Likelihood scale correction used by the posterior.
    nsteps, burn : int
        Fixed chain length and burn-in of each replication (steps), run in chunks of
        ``SamplerConfig.chunk`` (500) steps, between which the ``"laplace"`` proposal is
        refitted as in the workflow.
    nwalkers : int
    moves : str
        Sampler moves (:data:`sgdstat.posterior.moves.MOVES`; default
        :data:`~sgdstat.posterior.moves.DEFAULT_MOVES`, so SBC checks the sampler the
        workflow runs).
    """

    model: str = "sgd"
    kind: str = "gaussian_cbrt"
    dims: tuple = (12, 12, 24)
    grazing_cut_deg: float = 80.0
    corr_sigma: float = 0.0
    corr_length: float = 3.0
    corr_axes: int = 3
    scale: str = "none"
    nsteps: int = 2000
    burn: int = 500
    nwalkers: int = 32
    moves: str = DEFAULT_MOVES


def _forward(kind, value, cos_i):
    """The likelihood's transform ``T`` (see :mod:`sgdstat.fit.likelihood`)."""
    return np.log1p(value * cos_i) if kind == "gaussian_log" else np.cbrt(value)


def _inverse(kind, t, cos_i):
    """Inverse of :func:`_forward`."""
    return np.expm1(t) / cos_i if kind == "gaussian_log" else t**3


def _simulate_channel(sim: BRDFSimulation, truth: Mapping, rng: np.random.Generator):
    """One simulated channel: ``T(y) = T(f) + sigma * eps (+ g)``, as ``ChannelData``."""
    from sgdstat.synth import NoiseModel, gaussian_random_field, synthesize

    if sim.kind not in ("gaussian_cbrt", "gaussian_log"):
        raise ValueError(f"SBC simulates Gaussian kinds only, got {sim.kind!r}")
    model_params = {k: v for k, v in truth.items() if k != "sigma"}
    clean = synthesize(
        sim.model,
        model_params,
        dims=tuple(sim.dims),
        noise=NoiseModel(kind="none"),
        seed=int(rng.integers(2**31)),
    )
    data = clean.channel(0, grazing_cut_deg=sim.grazing_cut_deg)
    noise = truth["sigma"] * rng.standard_normal(len(data))
    if sim.corr_sigma > 0:
        if sim.corr_axes not in (2, 3):
            raise ValueError(f"corr_axes must be 2 or 3, got {sim.corr_axes!r}")
        dims = tuple(sim.dims[: sim.corr_axes])
        g = gaussian_random_field(dims, sim.corr_length, sim.corr_sigma, rng)
        noise = noise + g[(data.i, data.j, data.k)[: sim.corr_axes]]
    value = _inverse(sim.kind, _forward(sim.kind, data.value, data.cos_i) + noise, data.cos_i)
    return data.take(np.arange(len(data)), value=value)


def mle_fit(sim: BRDFSimulation, *, ipopt: Mapping | None = None) -> Callable:
    """Maximum-likelihood fit used by :func:`brdf_replication`.

    Returns ``fit(data) -> (z, cov)`` calling :func:`sgdstat.fit.mle.fit_channel` on all
    samples (no subsample) with its default multi-start design.

    Parameters
    ----------
    sim : BRDFSimulation
    ipopt : mapping, optional
        IPOPT option overrides.
    """
    from sgdstat.fit.mle import fit_channel

    def fit(data):
        res = fit_channel(
            data, sim.model, sim.kind, subsample=None, ipopt=None if ipopt is None else dict(ipopt)
        )
        return np.asarray(res.z, dtype=float), np.asarray(res.covariance, dtype=float)

    return fit


def brdf_replication(sim: BRDFSimulation, prior, *, fit: Callable | None = None) -> Callable:
    """Build the ``replicate`` callable of :func:`run_sbc` for a BRDF model.

    Parameters
    ----------
    sim : BRDFSimulation
    prior : Prior
        Over ``parameter_space(sim.model, sim.kind).names``; the same prior generates
        and analyses the data.
    fit : callable, optional
        ``fit(data) -> (z_hat array[d], cov array[d, d])``: maximum likelihood and
        Laplace covariance in the unconstrained coordinates (default
        :func:`mle_fit`).

    Returns
    -------
    callable
        ``replicate(truth, seed) -> (draws array[m, d], info dict)``. With a correlated
        component the noise parameter's reference value is the pseudo-true
        ``sqrt(sigma**2 + corr_sigma**2)`` (the marginal sd the iid Gaussian likelihood
        targets); ``info`` records it as ``sigma_ref`` and the run's ``temper``,
        ``acceptance``, ``tau_max``, ``rhat_max``.
    """
    from sgdstat.fit.likelihood import Likelihood
    from sgdstat.posterior.diagnostics import ConvergenceCriteria
    from sgdstat.posterior.sampler import (
        LogPosterior,
        SamplerConfig,
        laplace_walkers,
        run_ensemble,
        sampler_start,
    )
    from sgdstat.posterior.scale import residual_jacobian, scale_correction

    fit = fit or mle_fit(sim)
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
        data = _simulate_channel(sim, truth, rng)
        like = Likelihood(data, sim.model, sim.kind)
        z_hat, cov = fit(data)
        space = like.space
        indices = np.column_stack([data.i, data.j, data.k])
        resid = like.residuals(space.to_natural(z_hat))
        jac = residual_jacobian(like, z_hat) if sim.scale == "sandwich" else None
        corr = scale_correction(
            sim.scale, resid, indices, shape=tuple(sim.dims), jacobian=jac, weights=like.weight
        )
        post = LogPosterior(like.loglike, space, prior, temper=corr.temper)
        mode, start_cov = sampler_start(like, post, z_hat, cov)
        init = laplace_walkers(mode.z, start_cov, sim.nwalkers, post, seed)
        res = run_ensemble(post, init, space.names, seed=seed, config=cfg,
                           laplace=LaplaceProposal(mode.z, start_cov))
        d = res.diagnostics
        kept = res.chain[sim.burn :: d.thin]
        nat = space.to_natural(kept.reshape(-1, kept.shape[-1]))
        draws = np.column_stack([np.asarray(nat[n]) for n in prior.names])
        info = {
            "sigma_ref": float(np.hypot(truth["sigma"], sim.corr_sigma)),
            "temper": corr.temper,
            "acceptance": float(np.mean(d.acceptance)),
            "tau_max": float(np.max(d.tau)),
            "rhat_max": float(np.max(d.rhat)),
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
    "iid": {"corr_sigma": 0.0, "scale": "none"},
    "correlated_corrected": {"corr_sigma": 0.01, "corr_length": 1.0, "scale": "power"},
    "correlated_uncorrected": {"corr_sigma": 0.01, "corr_length": 1.0, "scale": "none"},
    "correlated_sandwich": {"corr_sigma": 0.01, "corr_length": 1.0, "scale": "sandwich"},
}
"""The SBC runs of the workflow: iid noise; spatially correlated noise (a 3-D
Gaussian-correlated field over ``(theta_h, theta_d, phi_d)`` bins, sd 0.01 in cube-root
units, correlation length 1 bin, added to the iid noise) with the power-posterior
correction, without it, and with the sandwich (HAC) temper."""


def run_variant(
    variant: str,
    *,
    replications: int,
    grid,
    seed: int,
    model: str = "ggx",
    kind: str = "gaussian_cbrt",
    nsteps: int = 2000,
    burn: int = 500,
    L: int = 99,
    progress: bool = True,
    fit: Callable | None = None,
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
        Model and Gaussian likelihood kind (default GGX: its maximum-likelihood fit
        takes about 0.5 s, the SGD fit about 10 s on a reduced grid).
    nsteps, burn : int
        Fixed chain length and burn-in per replication.
    L : int
        Draws per rank.
    progress : bool
    fit : callable, optional
        Replaces :func:`mle_fit`.
    overrides : mapping, optional
        :class:`BRDFSimulation` fields replacing those of the variant (e.g.
        ``{"corr_sigma": 0.01, "corr_length": 1.0}``).

    Returns
    -------
    SBCResult
        For correlated variants the rank and coverage of ``sigma`` use ``sigma_ref``.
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
    replicate = brdf_replication(sim, prior, fit=fit)
    result = run_sbc(
        replicate,
        prior,
        replications,
        L=L,
        seed=seed,
        progress=progress,
        reference={"sigma": "sigma_ref"} if sim.corr_sigma > 0 else None,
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
