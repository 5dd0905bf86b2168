"""An interrupted run resumed from emcee's HDF5 backend ends with the same chain."""

import numpy as np
import pytest

from sgdstat.posterior.diagnostics import ConvergenceCriteria
from sgdstat.posterior.ensemble import SamplerConfig, run_ensemble
from sgdstat.posterior.moves import LaplaceProposal


class Interrupted(RuntimeError):
    pass


def target(z):
    z = np.asarray(z)
    return -0.5 * (z[:, 0] ** 2 + 4.0 * (z[:, 1] - 0.5 * z[:, 0]) ** 2)


PROPOSAL = LaplaceProposal(np.zeros(2), [[1.0, 0.5], [0.5, 0.5]])  # target's covariance


def counting(limit=None):
    """``target`` that counts its calls in ``.n`` and raises after ``limit`` of them."""

    def f(z):
        f.n += 1
        if limit is not None and f.n > limit:
            raise Interrupted
        return target(z)

    f.n = 0
    return f


# Interrupted inside the first chunk, and inside the third (after two stored chunks); the
# moves make a varying number of calls per step, so the point is a fraction of the calls.
@pytest.mark.parametrize("fraction", [0.1, 0.6])
def test_resume_gives_identical_result(tmp_path, fraction):
    cfg = SamplerConfig(nwalkers=16, chunk=100, max_steps=400, progress=False,
                        criteria=ConvergenceCriteria(ess_min=1e9))  # run all four chunks
    init = np.random.default_rng(5).standard_normal((16, 2))
    calls = counting()
    ref = run_ensemble(calls, init, ("a", "b"), seed=9, config=cfg,
                       backend_path=tmp_path / "ref.h5", laplace=PROPOSAL)
    assert ref.chain.shape[0] == 400

    path = tmp_path / "run.h5"
    with pytest.raises(Interrupted):
        run_ensemble(counting(int(fraction * calls.n)), init, ("a", "b"), seed=9, config=cfg,
                     backend_path=path, laplace=PROPOSAL)
    resumed = run_ensemble(target, init, ("a", "b"), seed=9, config=cfg, backend_path=path,
                           laplace=PROPOSAL)

    assert resumed.chain.shape == ref.chain.shape
    np.testing.assert_array_equal(resumed.chain, ref.chain)
    np.testing.assert_array_equal(resumed.log_prob, ref.log_prob)
    np.testing.assert_array_equal(resumed.diagnostics.acceptance, ref.diagnostics.acceptance)
    assert resumed.diagnostics.reason == ref.diagnostics.reason


def test_in_memory_and_hdf5_runs_agree(tmp_path):
    cfg = SamplerConfig(nwalkers=16, chunk=100, max_steps=400, progress=False)
    init = np.random.default_rng(5).standard_normal((16, 2))
    mem = run_ensemble(target, init, ("a", "b"), seed=3, config=cfg, laplace=PROPOSAL)
    disk = run_ensemble(target, init, ("a", "b"), seed=3, config=cfg,
                        backend_path=tmp_path / "c.h5", laplace=PROPOSAL)
    np.testing.assert_array_equal(mem.chain, disk.chain)


def test_hdf5_file_is_opened_per_chunk_not_per_step(tmp_path, monkeypatch):
    """The backend opens the file a bounded number of times per chunk of steps: emcee's
    per-step state check reads the ensemble's shape and blob flag from memory."""
    import emcee

    opened = {"n": 0}
    original = emcee.backends.HDFBackend.open

    def counting_open(self, mode="r"):
        opened["n"] += 1
        return original(self, mode)

    monkeypatch.setattr(emcee.backends.HDFBackend, "open", counting_open)
    init = np.random.default_rng(5).standard_normal((16, 2))
    runs = {}
    for steps in (200, 400):  # the difference is the cost of two more chunks of 100 steps
        opened["n"] = 0
        cfg = SamplerConfig(nwalkers=16, chunk=100, max_steps=steps, progress=False,
                            give_up_after=1.0)  # run every chunk
        runs[steps] = run_ensemble(target, init, ("a", "b"), seed=9, config=cfg,
                                   backend_path=tmp_path / f"c{steps}.h5", laplace=PROPOSAL)
        runs[steps] = (runs[steps], opened["n"])
    per_chunk = (runs[400][1] - runs[200][1]) / 2
    assert per_chunk <= 10, f"{per_chunk} file openings per chunk of 100 steps"
    np.testing.assert_array_equal(runs[400][0].chain[:200], runs[200][0].chain)
