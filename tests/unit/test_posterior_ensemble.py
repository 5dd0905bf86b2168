"""Unit tests of sgdstat.posterior.ensemble (chunked runs, stopping, restarts, resume)."""

from dataclasses import replace

import numpy as np
import pytest

from sgdstat.posterior.ensemble import (
    STRAND_NATS,
    SamplerConfig,
    laplace_walkers,
    run_ensemble,
    stranded_walkers,
)
from sgdstat.posterior.moves import LaplaceProposal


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
    import sgdstat.posterior.ensemble as sampler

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


def test_laplace_walkers_span_all_directions_for_a_near_singular_covariance():
    from emcee.ensemble import walkers_independent

    a = np.array([1.0, 1.0 + 1e-13, 2.0])
    cov = np.outer(a, a) + np.diag([0.0, 0.0, 1e-30])  # rank one plus nothing
    w = laplace_walkers(np.zeros(3), cov, 32, std_normal, seed=3)
    assert walkers_independent(w)


def test_stranded_walkers_are_those_far_below_the_median():
    lp = np.zeros((100, 8))
    lp[:, 2] = -3 * STRAND_NATS
    lp[:40, 5] = -3 * STRAND_NATS  # came in during the first half: not stranded
    assert stranded_walkers(lp).tolist() == [i == 2 for i in range(8)]
    lp[:, :5] = -3 * STRAND_NATS  # more than half low: nothing to restart from
    assert not stranded_walkers(lp).any()


def _two_modes(z):
    """A standard normal at the origin, plus a narrow pit 60 nats below it at x0 = 30 that
    a walker started there does not leave under stretch moves (every proposal lands
    between the two, where the density is far lower)."""
    z = np.atleast_2d(z)
    main = -0.5 * np.sum(z**2, axis=1)
    pit = -60.0 - 0.5 * np.sum((z - [30.0, 0.0]) ** 2, axis=1) / 0.01
    return np.logaddexp(main, pit)


def test_a_split_ensemble_is_restarted_from_the_other_walkers(tmp_path):
    init = np.random.default_rng(0).standard_normal((16, 2))
    init[3] = [30.0, 0.0]  # stranded in the pit
    cfg = SamplerConfig(nwalkers=16, chunk=200, max_steps=4000, moves="stretch", progress=False)
    res = run_ensemble(_two_modes, init, ("a", "b"), seed=2, config=cfg)
    assert res.restarts == 1
    assert res.diagnostics.converged, res.diagnostics.reason
    assert np.all(np.abs(res.chain[:, :, 0]) < 10)  # the restarted chain never visits the pit
    none = run_ensemble(_two_modes, init, ("a", "b"), seed=2,
                        config=replace(cfg, max_restarts=0, max_steps=1000))
    assert none.restarts == 0 and not none.diagnostics.converged


def test_a_run_interrupted_after_a_restart_resumes_to_the_same_chain(tmp_path):
    init = np.random.default_rng(0).standard_normal((16, 2))
    init[3] = [30.0, 0.0]
    cfg = SamplerConfig(nwalkers=16, chunk=200, max_steps=2000, moves="stretch", progress=False,
                        criteria=replace(SamplerConfig().criteria, min_tau_multiple=1e9))
    whole = run_ensemble(_two_modes, init, ("a", "b"), seed=2, config=cfg)
    path = tmp_path / "chain.h5"
    first = run_ensemble(_two_modes, init, ("a", "b"), seed=2, backend_path=path,
                         config=replace(cfg, max_steps=400))  # restart at 200, then 200 more
    assert first.restarts == 1 and first.chain.shape[0] == 200
    resumed = run_ensemble(_two_modes, init, ("a", "b"), seed=2, config=cfg, backend_path=path)
    assert resumed.restarts == whole.restarts == 1
    np.testing.assert_array_equal(resumed.chain, whole.chain)
