"""Statistical and end-to-end checks of the maximum-likelihood fitter (slow).

* noise-free recovery of 30 published rows spread over the table, for SGD, Beckmann and
  GGX (reduced grid), with the documented non-identifiable rows checked for what the
  data do determine;
* calibration of the Laplace standard errors on 60 noisy synthetic fits;
* the 10 NBRDF stand-ins at full MERL resolution: every channel converges and reaches an
  objective no worse than the published parameters'.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from sgdstat.data.dataset import Material
from sgdstat.data.reference import CHANNELS, published_params, published_sgd
from sgdstat.data.synth import NoiseModel, params_from_sgd, synthesize
from sgdstat.fit.ipopt import IpoptProblem
from sgdstat.fit.likelihood import Likelihood
from sgdstat.fit.mle import fit_channel, objective_at
from sgdstat.fit.result import FitConvergenceWarning
from sgdstat.models.cook_torrance import brdf, specular

pytestmark = pytest.mark.slow

GRID = (20, 20, 40)
PARAM_RTOL = 1e-4
CURVE_RTOL = 1e-8
LOBE_INVISIBLE = 1e-6
"""rho_s / rho_d below which the lobe parameters are not identifiable (likelihood.md)."""
ILL_CONDITIONED = 1e12
"""Condition number of the noise-free Fisher information (Hessian of the objective in box
coordinates at the truth) above which the grid cannot separate the parameters in double
precision, e.g. a lobe narrower than the first theta_h bin (likelihood.md)."""
WEAK_CURVE_RTOL = 1e-5
"""BRDF recovery required of ill-conditioned rows where the lobe is resolved."""
LOBE_RESOLVED = 1e-4
"""Specular fraction of the BRDF below which a sample is in the lobe's tail: for a lobe
narrower than the first theta_h bin only the tail's samples see the lobe's width, and
there the BRDF is required within this (relative) instead (likelihood.md)."""


def _rows(n):
    table = published_sgd()
    idx = np.linspace(0, len(table) - 1, n).round().astype(int)
    return [(table.iloc[i]["material"], table.iloc[i]["channel"]) for i in idx]


ROWS_30 = _rows(30)


def _curve_error(model, fitted, truth, data):
    ang = (data.theta_h, data.theta_d, data.phi_d)
    f_hat = brdf(model, {k: fitted[k] for k in truth}, *ang)
    return float(np.max(np.abs(f_hat / brdf(model, truth, *ang) - 1.0)))


def _fisher_condition(model, truth, data):
    """Condition number of the objective's Hessian in box coordinates at the truth
    (noise-free data: the Gauss-Newton matrix), by AD through IpoptProblem."""
    lik = Likelihood(data, model)
    prob = IpoptProblem(lik, lik.space.model_names)
    ev = np.linalg.eigvalsh(prob.hessian(lik.space.to_box({**truth, "sigma": 1.0})[prob.index]))
    return np.inf if ev[0] <= 0 else ev[-1] / ev[0]


@pytest.mark.parametrize("model", ["sgd", "beckmann", "ggx"])
@pytest.mark.parametrize("material,channel", ROWS_30)
def test_noise_free_recovery_30_rows(model, material, channel):
    """Recovery within 1e-4 (parameters) and 1e-8 (BRDF); or, for the documented
    non-identifiable rows, what the data do determine: rho_d and the BRDF when the lobe
    is invisible; when the Fisher information is singular in double precision (the test
    computes the condition number), the BRDF to 1e-5 wherever the lobe is at least 1e-4
    of it, and to 1e-4 in the lobe's tail."""
    truth = params_from_sgd(model, published_params(material, channel))
    data = synthesize(model, truth, dims=GRID, noise=NoiseModel(kind="none")).channel(0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FitConvergenceWarning)
        res = fit_channel(data, model, subsample=None, laplace=False, ipopt={"tol": 1e-14})
    err = _curve_error(model, res.params, truth, data)
    if truth["rho_s"] < LOBE_INVISIBLE * truth["rho_d"]:
        assert err <= CURVE_RTOL
        assert res.params["rho_d"] == pytest.approx(truth["rho_d"], rel=PARAM_RTOL)
        return
    recovered = err <= CURVE_RTOL and all(
        res.params[k] == pytest.approx(v, rel=PARAM_RTOL, abs=1e-8) for k, v in truth.items())
    if not recovered:
        cond = _fisher_condition(model, truth, data)
        assert cond > ILL_CONDITIONED, (err, res.params, truth)
        ang = (data.theta_h, data.theta_d, data.phi_d)
        resolved = specular(model, truth, *ang) >= LOBE_RESOLVED * brdf(model, truth, *ang)
        rel = np.abs(brdf(model, {k: res.params[k] for k in truth}, *ang)
                     / brdf(model, truth, *ang) - 1.0)
        assert np.max(rel[resolved]) <= WEAK_CURVE_RTOL, (np.max(rel[resolved]), cond)
        assert err <= LOBE_RESOLVED, (err, cond)


def _cbrt_gaussian_data(model, truth, sigma, seed, dims):
    """Data drawn from the default likelihood itself: cbrt(y) = cbrt(f) + sigma * N(0, 1)."""
    clean = synthesize(model, truth, dims=dims, noise=NoiseModel(kind="none"))
    rng = np.random.default_rng(seed)
    v = clean.values
    noisy = np.where(v >= 0, (np.cbrt(v) + sigma * rng.standard_normal(v.shape)) ** 3, v)
    return Material("synthetic", None, dims, np.maximum(noisy, 0.0) * (v >= 0) + v * (v < 0))


def _coverage_rows():
    """Published rows whose truth is inside the box, with a visible lobe (20 rows)."""
    table = published_sgd()
    ok = ((table.rho_s > 0.05 * table.rho_d) & (table.p > 0.05) & (table.alpha > 1e-3)
          & (table.F0 - table.F1 < 0.999) & (table.F0 > 1e-3))
    chosen = table[ok]
    idx = np.linspace(0, len(chosen) - 1, 20).round().astype(int)
    return [(chosen.iloc[i]["material"], chosen.iloc[i]["channel"]) for i in idx]


def test_laplace_standard_errors_cover_the_truth():
    """In >= 95 % of 60 noisy fits every model parameter is within 3 Laplace standard
    errors of the truth (20 rows x 3 seeds, SGD, reduced grid)."""
    hits, total, misses = 0, 0, []
    for row, (material, channel) in enumerate(_coverage_rows()):
        truth = params_from_sgd("sgd", published_params(material, channel))
        for rep in range(3):
            seed = 1000 * row + rep  # a separate noise draw for every fit
            mat = _cbrt_gaussian_data("sgd", truth, 0.01, seed, (16, 16, 32))
            res = fit_channel(mat.channel(0), "sgd", subsample=None)
            total += 1
            z = {k: abs(res.params[k] - v) / res.std_errors[k] for k, v in truth.items()}
            if res.hessian_pd and max(z.values()) <= 3.0:
                hits += 1
            else:
                misses.append((material, channel, seed, {k: round(x, 2) for k, x in z.items()}))
    print(f"\ncoverage: {hits} of {total} fits have every parameter within 3 SE; misses {misses}")
    assert total == 60
    assert hits >= 0.95 * total, misses


@pytest.mark.parametrize("model", ["sgd", "beckmann", "ggx"])
def test_nbrdf_stand_ins_full_grid(nbrdf_merl_dir, model):
    """Every channel of the 10 NBRDF stand-ins converges and its objective is <= the
    objective at the published parameters (mapped to the model by params_from_sgd)."""
    report = []
    for name in nbrdf_merl_dir.materials:
        mat = Material.from_file(nbrdf_merl_dir(name))
        for c, color in enumerate(CHANNELS):
            data = mat.channel(c)
            res = fit_channel(data, model, subsample=5000)
            start = params_from_sgd(model, published_params(name, color))
            at_pub, _ = objective_at(Likelihood(data, model), start)
            report.append((name, color, res.status, res.objective, at_pub, res.wall_time))
            assert res.success, report[-1]
            assert res.objective <= at_pub, report[-1]
    print("\n".join(f"{r[0]:22s} {r[1]:6s} {r[2]:26s} {r[3]:.6e} {r[4]:.6e} {r[5]:6.1f}s"
                    for r in report))
