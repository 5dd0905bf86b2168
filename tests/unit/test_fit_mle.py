"""Maximum-likelihood fits: noise-free recovery (3 published rows per model), a documented
non-identifiability, starts summary, unconverged fits, JSON results, profiled objectives."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from sgdstat.data.reference import published_params
from sgdstat.data.synth import NoiseModel, params_from_sgd, synthesize
from sgdstat.fit.likelihood import Likelihood
from sgdstat.fit.mle import fit_channel, objective_at
from sgdstat.fit.result import FitConvergenceWarning
from sgdstat.fit.starts import linear_start
from sgdstat.models.cook_torrance import brdf

DIMS = (12, 12, 24)
ROWS = [("alum-bronze", "green"), ("blue-rubber", "blue"), ("alum-bronze", "red")]
"""A glossy metal, a row with p > 1, and a row with F0 - F1 = 1 exactly (active constraint)."""

PARAM_RTOL = 1e-4
CURVE_RTOL = 1e-8


def _noise_free(model, material, channel, dims=DIMS):
    truth = params_from_sgd(model, published_params(material, channel))
    data = synthesize(model, truth, dims=dims, noise=NoiseModel(kind="none")).channel(0)
    return truth, data


def _curve_error(model, fitted, truth, data):
    ang = (data.theta_h, data.theta_d, data.phi_d)
    f_hat = brdf(model, {k: fitted[k] for k in truth}, *ang)
    f_true = brdf(model, truth, *ang)
    return float(np.max(np.abs(f_hat / f_true - 1.0)))


def assert_recovered(model, result, truth, data):
    """Parameters within 1e-4 relative (absolute 1e-8 for a truth below 1e-6: p on its
    bound), model values within 1e-8 relative at every sample."""
    for k, v in truth.items():
        assert result.params[k] == pytest.approx(v, rel=PARAM_RTOL, abs=1e-8), k
    assert _curve_error(model, result.params, truth, data) <= CURVE_RTOL


@pytest.mark.parametrize("model", ["sgd", "beckmann", "ggx"])
@pytest.mark.parametrize("material,channel", ROWS)
def test_noise_free_recovery(model, material, channel):
    truth, data = _noise_free(model, material, channel)
    res = fit_channel(data, model, subsample=None, laplace=False)
    assert res.success, res.status
    assert_recovered(model, res, truth, data)
    assert 1 <= res.starts["n_within_tol"] <= res.starts["n_starts"]


def test_rho_s_zero_leaves_the_lobe_unidentified():
    """black-fabric red has rho_s = 2e-16: the data fix rho_d, but alpha, p, F0, F1 only
    shape a lobe of relative size ~1e-13, so any values fit (IPOPT may wander along the
    flat directions and stop at its iteration limit); documented in likelihood.md."""
    truth, data = _noise_free("sgd", "black-fabric", "red")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FitConvergenceWarning)
        res = fit_channel(data, "sgd", subsample=None, laplace=False, ipopt={"max_iter": 50})
    assert res.params["rho_d"] == pytest.approx(truth["rho_d"], rel=PARAM_RTOL)
    assert _curve_error("sgd", res.params, truth, data) <= CURVE_RTOL
    other = dict(truth, alpha=0.5 * truth["alpha"], p=1.0, F0=0.2, F1=0.1)
    assert _curve_error("sgd", other, truth, data) < 1e-10


def test_starts_summary_and_json_round_trip():
    truth = params_from_sgd("beckmann", published_params("alum-bronze", "blue"))
    data = synthesize("beckmann", truth, dims=DIMS,
                      noise=NoiseModel(kind="lognormal", sigma=0.05), seed=1).channel(2)
    res = fit_channel(data, "beckmann", subsample=2000, seed=3)
    assert res.n_subsample == 2000 and res.n_samples == len(data)
    s = res.starts
    assert s["n_candidates"] == 6 and s["n_starts"] == 4 and len(s["objectives"]) == 4
    best = min(s["objectives"])
    within = sum(abs(o - best) <= 1e-6 * abs(best) for o in s["objectives"])
    assert s["n_within_tol"] == within
    back = json.loads(res.to_json())
    assert back["params"] == res.params and back["channel"] == "blue"
    assert set(back["std_errors"]) == set(res.names) and len(back["covariance"]) == len(res.names)
    assert res.hessian_pd and all(np.isfinite(list(res.std_errors.values())))
    lik = Likelihood(data, "beckmann")
    at_truth, noise = objective_at(lik, truth)
    assert res.objective <= at_truth
    assert noise["sigma"] == pytest.approx(np.sqrt(2 * at_truth), rel=1e-12)


def test_student_t_profiles_noise_and_beats_truth():
    truth = {"rho_d": 0.1, "rho_s": 0.3, "alpha": 0.15, "F0": 0.05, "F1": 0.0}
    data = synthesize("ggx", truth, dims=(12, 12, 24),
                      noise=NoiseModel(kind="lognormal", sigma=0.05),
                      seed=2).channel(0)
    res = fit_channel(data, "ggx", "student_t_cbrt", subsample=None)
    assert res.success and set(res.params) == {*truth, "sigma", "nu"}
    at_truth, noise = objective_at(Likelihood(data, "ggx", "student_t_cbrt"), truth)
    assert res.objective <= at_truth and set(noise) == {"sigma", "nu"}


def test_unconverged_fit_warns_and_returns():
    truth, data = _noise_free("beckmann", *ROWS[0], dims=(10, 10, 20))
    with pytest.warns(FitConvergenceWarning, match=r"synthetic.*red.*did not converge"):
        res = fit_channel(data, "beckmann", subsample=None, laplace=False,
                          ipopt={"max_iter": 1})
    assert not res.success and res.status == "Maximum_Iterations_Exceeded"


def test_linear_start_is_exact_at_the_true_shape():
    """At the true lobe shape the noise-free model is linear in (rho_d, rho_s, rho_s F0,
    rho_s F1), so the linear solve returns the truth."""
    truth, data = _noise_free("ggx", *ROWS[0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        start = linear_start(Likelihood(data, "ggx"), {"alpha": truth["alpha"]})
    for k in ("rho_d", "rho_s", "F0", "F1"):
        assert start[k] == pytest.approx(truth[k], rel=1e-7, abs=1e-9), k


def test_log_likelihood_kind_recovers_noise_free_truth():
    """The Löw et al. log-transform kind recovers the truth like the default."""
    truth = {"rho_d": 0.1, "rho_s": 0.3, "alpha": 0.15, "F0": 0.05, "F1": 0.0}
    data = synthesize("ggx", truth, dims=(12, 12, 24), noise=NoiseModel(kind="none")).channel(0)
    res = fit_channel(data, "ggx", "gaussian_log", subsample=None, laplace=False)
    assert res.success
    assert_recovered("ggx", res, truth, data)


def test_rejected_pins_are_not_retried_on_later_stages(monkeypatch):
    """An SGD alpha of ~3e-4 is within NEAR_ACTIVE of its 1e-6 bound in natural units; the
    pinned re-solve loses by orders of magnitude on the multi-start subsample, so the
    polish stages (which cost most at full resolution) do not repeat it."""
    from sgdstat.fit import active_set, ipopt

    truth = params_from_sgd("sgd", published_params("aventurnine", "red"))
    assert truth["alpha"] < active_set.NEAR_ACTIVE
    data = synthesize("sgd", truth, dims=(16, 16, 32),
                      noise=NoiseModel(kind="lognormal", sigma=0.03), seed=3).channel(0)
    calls = []
    original = ipopt.IpoptProblem.solve

    def solve(self, y0, **kw):
        out = original(self, y0, **kw)
        calls.append((self.likelihood.n, tuple(kw.get("pin", ())), out["objective"]))
        return out

    monkeypatch.setattr(ipopt.IpoptProblem, "solve", solve)
    res = fit_channel(data, "sgd", subsample=1000, intermediate=3000, laplace=False)
    assert res.success
    sizes = sorted({n for n, _, _ in calls})
    assert len(sizes) == 3
    first = [(pin, obj) for n, pin, obj in calls if n == sizes[0] and pin]
    assert first and all("alpha>=lo" in pin for pin, _ in first)
    free = min(obj for n, pin, obj in calls if n == sizes[0] and not pin)
    assert all(obj > (1 + active_set.REJECT_MARGIN) * free for _, obj in first)
    assert not [pin for n, pin, _ in calls if n > sizes[0] and pin]
