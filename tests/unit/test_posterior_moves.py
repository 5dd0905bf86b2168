"""Unit tests of sgdstat.posterior.moves: the Laplace proposal and the move sets."""

import numpy as np
import pytest
from scipy import stats

from sgdstat.posterior.moves import MOVES, LaplaceProposal, laplace_root, make_moves

MEAN = np.array([0.5, -1.0, 2.0])
COV = np.array([[2.0, 0.6, -0.3], [0.6, 1.0, 0.2], [-0.3, 0.2, 0.5]])


def test_root_reproduces_a_well_conditioned_covariance():
    root = laplace_root(COV)
    np.testing.assert_allclose(root @ root.T, COV, rtol=1e-12, atol=1e-14)


def test_root_of_a_singular_covariance_spans_every_direction():
    singular = np.array([[1.0, 1.0], [1.0, 1.0]])
    root = laplace_root(singular)
    evals = np.linalg.eigvalsh(root @ root.T)
    assert evals.min() > 0 and evals.min() / evals.max() > 1e-7


def test_log_density_is_scipys_multivariate_t_up_to_a_constant():
    q = LaplaceProposal(MEAN, COV, df=4.0)
    x = np.random.default_rng(0).standard_normal((50, 3)) * 3.0
    ref = stats.multivariate_t(loc=MEAN, shape=COV, df=4.0).logpdf(x)
    diff = q.log_density(x) - ref
    np.testing.assert_allclose(diff, diff[0], atol=1e-10)


def test_draws_have_the_t_covariance_and_the_hastings_terms_are_the_density_ratio():
    q = LaplaceProposal(MEAN, COV, df=6.0)
    old = np.zeros((200_000, 3))
    new, log_ratio = q(old, np.random.RandomState(1))
    np.testing.assert_allclose(new.mean(0), MEAN, atol=0.02)
    np.testing.assert_allclose(np.cov(new.T), 6.0 / 4.0 * COV, rtol=0.05, atol=0.02)
    np.testing.assert_allclose(log_ratio, q.log_density(old) - q.log_density(new))


def test_proposals_do_not_depend_on_the_current_walkers():
    q = LaplaceProposal(MEAN, COV)
    a, _ = q(np.zeros((8, 3)), np.random.RandomState(3))
    b, _ = q(np.full((8, 3), 5.0), np.random.RandomState(3))
    np.testing.assert_array_equal(a, b)


def test_make_moves_weights_and_errors():
    import emcee

    moves = make_moves("laplace", LaplaceProposal(MEAN, COV))
    assert isinstance(moves[0][0], emcee.moves.MHMove)
    assert sum(w for _, w in moves) == pytest.approx(1.0)
    assert isinstance(make_moves("stretch"), emcee.moves.StretchMove)
    assert [type(m) for m, _ in make_moves("de")] == [emcee.moves.DEMove,
                                                      emcee.moves.DESnookerMove]
    with pytest.raises(ValueError, match="Laplace proposal"):
        make_moves("laplace")
    with pytest.raises(ValueError, match="unknown moves 'gibbs'"):
        make_moves("gibbs")
    assert set(MOVES) == {"laplace", "de", "stretch"}


def test_refit_recentres_on_the_sample_moments():
    draws = np.random.default_rng(4).multivariate_normal(MEAN, COV, size=5000)
    q = LaplaceProposal(np.zeros(3), np.eye(3))
    q.refit(draws)
    np.testing.assert_allclose(q.mean, draws.mean(0), rtol=0, atol=1e-12)
    np.testing.assert_allclose(q.root @ q.root.T, np.cov(draws.T), rtol=1e-10, atol=1e-12)


def test_run_ensemble_refits_a_copy_not_the_callers_proposal():
    from sgdstat.posterior.ensemble import SamplerConfig, run_ensemble

    q = LaplaceProposal(np.full(2, 3.0), 0.1 * np.eye(2))
    cfg = SamplerConfig(nwalkers=8, chunk=20, max_steps=60, progress=False, give_up_after=1.0)
    init = np.random.default_rng(0).standard_normal((8, 2))
    run_ensemble(lambda z: -0.5 * np.sum(z**2, axis=-1), init, ("a", "b"), seed=1,
                 config=cfg, laplace=q)
    np.testing.assert_array_equal(q.mean, [3.0, 3.0])
    np.testing.assert_allclose(q.root @ q.root.T, 0.1 * np.eye(2))
