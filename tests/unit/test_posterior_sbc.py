"""Unit tests of the SBC statistics (sgdstat.posterior.sbc) on a conjugate normal model.

Model: mu ~ N(0, 1), y_1..n | mu ~ N(mu, 1); the
exact posterior is N(sum y / (n + 1), 1 / (n + 1)). Exact draws must pass; draws from a
posterior three times too narrow must fail the rank test and under-cover.
"""

import numpy as np
import pytest
from scipy import stats

from sgdstat.posterior.sbc import (
    SBCResult,
    binomial_band,
    interval_covers,
    rank_chi2,
    run_sbc,
    sbc_rank,
    write_report,
)


class NormalPrior:
    names = ("mu",)

    def sample(self, size, seed):
        return {"mu": np.random.default_rng(seed).standard_normal(size)}


def conjugate(scale):
    def replicate(truth, seed):
        rng = np.random.default_rng(seed)
        y = truth["mu"] + rng.standard_normal(10)
        mean, sd = y.sum() / 11, np.sqrt(1 / 11)
        return (mean + scale * sd * rng.standard_normal((400, 1))), {"ok": True}

    return replicate


def test_rank_and_cover_primitives():
    draws = np.arange(10.0)[:, None] * np.ones((1, 2))
    np.testing.assert_array_equal(sbc_rank(np.array([3.5, -1.0]), draws), [4, 0])
    np.testing.assert_array_equal(interval_covers(np.array([4.5, 20.0]), draws, 0.9), [True, False])
    chi2, p = rank_chi2(np.arange(100), L=99, nbins=10)
    assert chi2 == 0.0 and p == pytest.approx(1.0)
    with pytest.raises(ValueError, match="divide"):
        rank_chi2(np.arange(10), L=99, nbins=7)
    lo, hi = binomial_band(200, 0.9, 0.01)
    assert lo < 0.9 < hi and lo == pytest.approx(stats.binom(200, 0.9).ppf(0.005) / 200)


def test_exact_posterior_is_calibrated():
    res = run_sbc(conjugate(1.0), NormalPrior(), 200, L=99, seed=1, progress=False)
    t = res.table(nbins=10)
    # exact posterior: rank test passes at 1%, coverage inside the 99% binomial band
    assert t.loc["mu", "pvalue"] > 0.01
    assert t.loc["mu", "coverage_low"] <= t.loc["mu", "coverage"] <= t.loc["mu", "coverage_high"]


def test_overconfident_posterior_is_detected():
    res = run_sbc(conjugate(1 / 3), NormalPrior(), 200, L=99, seed=1, progress=False)
    t = res.table(nbins=10)
    assert t.loc["mu", "pvalue"] < 1e-6
    assert t.loc["mu", "coverage"] < 0.6  # nominal 0.9; expected ~0.43 at a third the width


def test_report_files(tmp_path):
    res = run_sbc(conjugate(1.0), NormalPrior(), 40, L=99, seed=2, progress=False)
    assert isinstance(res, SBCResult) and list(res.ranks["ok"]) == [True] * 40
    paths = write_report(res, tmp_path / "sbc", nbins=5, title="conjugate")
    text = (tmp_path / "sbc" / "report.md").read_text()
    assert "| mu |" in text and (tmp_path / "sbc" / "ranks.png").stat().st_size > 1000
    assert set(paths) == {"ranks", "summary", "markdown", "plot"}
