"""Unit tests of sgdstat.posterior.sampler (API behaviour and error cases)."""

from dataclasses import replace

import numpy as np
import pytest

from sgdstat.fit.transforms import parameter_space
from sgdstat.posterior.moves import LaplaceProposal
from sgdstat.posterior.priors import Prior
from sgdstat.posterior.sampler import (
    LogPosterior,
    SamplerConfig,
    laplace_walkers,
    run_ensemble,
    start_inside,
)


def std_normal(z):
    return -0.5 * np.sum(np.asarray(z) ** 2, axis=-1)


STD = LaplaceProposal(np.zeros(2), np.eye(2))  # the default moves' proposal for std_normal


def test_config_from_mapping():
    cfg = SamplerConfig.from_config(
        {
            "nwalkers": 24,
            "chunk": 100,
            "criteria": {"rhat_max": 1.02, "acceptance_range": [0.05, 0.95]},
        }
    )
    assert cfg.nwalkers == 24 and cfg.chunk == 100
    assert cfg.criteria.rhat_max == 1.02 and cfg.criteria.acceptance_range == (0.05, 0.95)
    with pytest.raises(ValueError, match="unknown sampler settings"):
        SamplerConfig.from_config({"nwalker": 3})


def test_laplace_walkers_stay_in_support_and_are_seeded():
    def half_space(z):  # support x0 > 0.5, mean at 1: many N(1, 1) draws fall outside
        return np.where(z[:, 0] > 0.5, std_normal(z - 1.0), -np.inf)

    a = laplace_walkers(np.ones(2), np.eye(2), 32, half_space, seed=4)
    b = laplace_walkers(np.ones(2), np.eye(2), 32, half_space, seed=4)
    assert a.shape == (32, 2)
    np.testing.assert_array_equal(a, b)
    assert np.all(a[:, 0] > 0.5)
    c = laplace_walkers(np.ones(2), np.eye(2), 32, half_space, seed=4, max_tries=0)
    assert np.all(c[:, 0] > 0.5)  # shrinking towards the mode
    with pytest.raises(ValueError, match="not finite"):
        laplace_walkers(np.zeros(2), np.eye(2), 8, half_space, seed=0)


def test_log_posterior_adds_prior_jacobian_and_tempered_likelihood():
    space = parameter_space("sgd", "gaussian_cbrt")
    prior = Prior(space.names)
    calls = []

    def loglike(natural):
        calls.append(natural["alpha"].shape)
        return -np.ones(natural["alpha"].shape[0]) * 10.0

    z = space.to_unconstrained(prior.sample(6, seed=2))
    post = LogPosterior(loglike, space, prior, temper=0.25)
    out = post(z)
    nat = space.to_natural(z)
    np.testing.assert_allclose(out, prior.log_prob(nat) + space.log_jacobian(z) - 2.5, rtol=1e-13)
    assert calls == [(6, 1)]  # one batched call with (nw, 1) columns
    assert post.names == space.names


def test_log_posterior_skips_likelihood_outside_prior():
    space = parameter_space("ggx", "gaussian_cbrt")
    prior = Prior(space.names, {"fresnel": {"f0_max": 1.0, "f_normal_min": 0.0}})
    nat = prior.sample(4, seed=1)
    nat["F0"] = np.array([0.5, 2.0, 0.5, 0.5])  # second walker outside F0 <= 1
    seen = []

    def loglike(natural):
        seen.append(natural["F0"].ravel().copy())
        return np.zeros(natural["F0"].shape[0])

    out = LogPosterior(loglike, space, prior)(space.to_unconstrained(nat))
    assert out[1] == -np.inf and np.all(np.isfinite(out[[0, 2, 3]]))
    assert seen[0].size == 3
    with pytest.raises(ValueError, match="temper"):
        LogPosterior(loglike, space, prior, temper=0.0)


def test_run_rejects_other_seed_on_resume(tmp_path):
    cfg = SamplerConfig(nwalkers=8, chunk=20, max_steps=20, progress=False)
    init = np.random.default_rng(0).standard_normal((8, 2))
    path = tmp_path / "chain.h5"
    run_ensemble(std_normal, init, ("a", "b"), seed=1, config=cfg, backend_path=path,
                 laplace=STD)
    with pytest.raises(ValueError, match="seed"):
        run_ensemble(std_normal, init, ("a", "b"), seed=2, config=cfg, backend_path=path,
                     laplace=STD)
    with pytest.raises(ValueError, match="nwalkers"):
        run_ensemble(std_normal, init[:6], ("a", "b"), seed=1, config=cfg, laplace=STD)


def test_max_steps_stops_unconverged_run():
    cfg = SamplerConfig(nwalkers=8, chunk=25, max_steps=60, progress=False, give_up_after=1.0)
    init = np.random.default_rng(0).standard_normal((8, 2))
    res = run_ensemble(std_normal, init, ("a", "b"), seed=1, config=cfg, laplace=STD)
    assert res.chain.shape == (60, 8, 2) and res.log_prob.shape == (60, 8)
    assert not res.diagnostics.converged
    assert res.flat().shape[1] == 2


def test_a_chain_that_cannot_meet_the_length_criterion_is_stopped_early(monkeypatch):
    import sgdstat.posterior.diagnostics as diagnostics
    import sgdstat.posterior.sampler as sampler

    def slow(chain):  # every tau at 100 steps: 50 tau = 5000 > max_steps
        return np.full(np.shape(chain)[2], 100.0)

    monkeypatch.setattr(sampler, "autocorr_times", slow)
    monkeypatch.setattr(diagnostics, "autocorr_times", slow)
    init = np.random.default_rng(0).standard_normal((16, 2))
    cfg = SamplerConfig(nwalkers=16, chunk=250, max_steps=2000, progress=False)
    res = run_ensemble(std_normal, init, ("a", "b"), seed=1, config=cfg, laplace=STD)
    d = res.diagnostics
    assert res.chain.shape[0] == 500  # the first chunk boundary at or after 0.25 * max_steps
    assert not d.converged
    assert d.reason.endswith("stopped at step 500: 50 tau_max = 5000 steps > max_steps 2000")
    full = run_ensemble(std_normal, init, ("a", "b"), seed=1,
                        config=replace(cfg, give_up_after=1.0), laplace=STD)
    assert full.chain.shape[0] == 2000 and "stopped" not in full.diagnostics.reason
    np.testing.assert_array_equal(full.chain[:500], res.chain)
    monkeypatch.setattr(sampler, "autocorr_times", lambda chain: np.full(2, 39.0))
    assert run_ensemble(std_normal, init, ("a", "b"), seed=1,  # 50 tau = 1950: go on
                        config=cfg, laplace=STD).chain.shape[0] == 2000


def test_start_inside_projects_a_mode_outside_the_prior():
    space = parameter_space("ggx", "gaussian_cbrt")
    prior = Prior(space.names, {"sigma": {"dist": "loguniform", "low": 1e-3, "high": 0.05}})
    nat = {k: v[0] for k, v in prior.sample(1, seed=0).items()}
    z_in = space.to_unconstrained(nat)
    np.testing.assert_array_equal(start_inside(space, prior, z_in), z_in)
    z_out = space.to_unconstrained({**nat, "sigma": 0.3})
    z_new = start_inside(space, prior, z_out)
    assert np.isfinite(prior.log_prob(space.to_natural(z_new[None]))[0])
    assert space.to_natural(z_new)["sigma"] == pytest.approx(0.05, rel=1e-5)
    np.testing.assert_allclose(np.delete(z_new, -1), np.delete(z_out, -1), rtol=1e-12)


def test_settings_from_workflow_config():
    from sgdstat.posterior.sampler import settings_from_config

    cfg = {
        "subsample": 12000,
        "correction": "none",
        "nwalkers": 40,
        "max_steps": 5000,
        "moves": "de",
        "tau_factor": 60,
        "priors": {"rho_scale": 0.5, "F0_max": 3.0},
    }
    s = settings_from_config(cfg)
    assert s["scale"] == "none" and s["n_sub_max"] == 12000
    assert s["config"].nwalkers == 40 and s["config"].max_steps == 5000
    assert s["config"].moves == "de" and settings_from_config({})["config"].moves == "laplace"
    assert s["config"].criteria.min_tau_multiple == 60
    prior = Prior(("rho_d", "rho_s", "F0", "F1"), s["prior_config"])
    assert prior.marginals["rho_s"].scale == 0.5 and prior.fresnel.f0_max == 3.0


def test_laplace_walkers_span_all_directions_for_a_near_singular_covariance():
    from emcee.ensemble import walkers_independent

    a = np.array([1.0, 1.0 + 1e-13, 2.0])
    cov = np.outer(a, a) + np.diag([0.0, 0.0, 1e-30])  # rank one plus nothing
    w = laplace_walkers(np.zeros(3), cov, 32, std_normal, seed=3)
    assert walkers_independent(w)
