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
