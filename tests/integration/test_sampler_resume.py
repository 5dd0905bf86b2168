"""An interrupted run resumed from emcee's HDF5 backend ends with the same chain."""

import numpy as np
import pytest

from sgdstat.posterior.sampler import SamplerConfig, run_ensemble


class Interrupted(RuntimeError):
    pass


def target(z):
    z = np.asarray(z)
    return -0.5 * (z[:, 0] ** 2 + 4.0 * (z[:, 1] - 0.5 * z[:, 0]) ** 2)


def interrupting_after(ncalls):
    count = {"n": 0}

    def f(z):
        count["n"] += 1
        if count["n"] > ncalls:
            raise Interrupted
        return target(z)

    return f


@pytest.mark.parametrize("ncalls", [37, 500])  # inside the first chunk; after two chunks
def test_resume_gives_identical_result(tmp_path, ncalls):
    cfg = SamplerConfig(nwalkers=16, chunk=100, max_steps=800, progress=False)
    init = np.random.default_rng(5).standard_normal((16, 2))
    ref = run_ensemble(
        target, init, ("a", "b"), seed=9, config=cfg, backend_path=tmp_path / "ref.h5"
    )

    path = tmp_path / "run.h5"
    with pytest.raises(Interrupted):
        run_ensemble(
            interrupting_after(ncalls), init, ("a", "b"), seed=9, config=cfg, backend_path=path
        )
    resumed = run_ensemble(target, init, ("a", "b"), seed=9, config=cfg, backend_path=path)

    assert resumed.chain.shape == ref.chain.shape
    np.testing.assert_array_equal(resumed.chain, ref.chain)
    np.testing.assert_array_equal(resumed.log_prob, ref.log_prob)
    np.testing.assert_array_equal(resumed.diagnostics.acceptance, ref.diagnostics.acceptance)
    assert resumed.diagnostics.reason == ref.diagnostics.reason


def test_in_memory_and_hdf5_runs_agree(tmp_path):
    cfg = SamplerConfig(nwalkers=16, chunk=100, max_steps=400, progress=False)
    init = np.random.default_rng(5).standard_normal((16, 2))
    mem = run_ensemble(target, init, ("a", "b"), seed=3, config=cfg)
    disk = run_ensemble(
        target, init, ("a", "b"), seed=3, config=cfg, backend_path=tmp_path / "c.h5"
    )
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
                                   backend_path=tmp_path / f"c{steps}.h5")
        runs[steps] = (runs[steps], opened["n"])
    per_chunk = (runs[400][1] - runs[200][1]) / 2
    assert per_chunk <= 10, f"{per_chunk} file openings per chunk of 100 steps"
    np.testing.assert_array_equal(runs[400][0].chain[:200], runs[200][0].chain)
