"""Simulation-based calibration (Talts, Betancourt, Simpson, Vehtari & Gelman 2018).

For replications ``r = 1..R``: draw ``theta_r`` from the prior, simulate data from
``theta_r``, sample the posterior, and record per parameter

* the rank ``#{l : theta_l < theta_r}`` among ``L`` posterior draws taken far apart in
  the chain (uniform on ``{0, ..., L}`` when the posterior is exact);
* whether ``theta_r`` falls in the central ``level`` (default 90%) posterior interval.

Uniformity of the ranks is tested with a chi-square test on ``nbins`` equal groups of
rank values (``nbins`` must divide ``L + 1``); coverage is compared with the
``Binomial(R, level)`` law of an exact posterior.

The BRDF replication and the workflow's variants are in :mod:`sgdstat.posterior.sbc_brdf`.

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

_log = logging.getLogger(__name__)

__all__ = [
    "SBCResult",
    "sbc_rank",
    "rank_chi2",
    "interval_covers",
    "binomial_band",
    "run_sbc",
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
