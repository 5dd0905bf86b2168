"""The chunked HDF5 backend writes what emcee's own HDFBackend writes for the same run."""

import emcee
import h5py
import numpy as np
import pytest

from sgdstat.posterior.hdf_backend import GROUP, ChunkedHDFBackend, make_backend

CHANGED = (f"emcee {emcee.__version__} changed its backend protocol or HDF5 layout: "
           "sgdstat/posterior/hdf_backend.py must follow it")


def log_prob(z):
    return -0.5 * np.sum(np.asarray(z) ** 2 * [1.0, 4.0], axis=-1)


def run(backend, chunks=(30, 50), nwalkers=8):
    """A seeded emcee run in ``chunks`` of steps, each continuing the last state."""
    sampler = emcee.EnsembleSampler(nwalkers, 2, log_prob, vectorize=True, backend=backend)
    init = np.random.default_rng(1).standard_normal((nwalkers, 2))
    state = emcee.State(init, random_state=np.random.RandomState(3).get_state())
    for n in chunks:
        state = sampler.run_mcmc(state, n, progress=False)
        if hasattr(backend, "flush"):
            backend.flush()
    return state


def stored(path):
    """Datasets and attributes of the run's group."""
    with h5py.File(path, "r") as f:
        g = f[GROUP]
        return {k: g[k][...] for k in g}, dict(g.attrs)


def test_file_equals_emcees_for_the_same_run(tmp_path):
    run(emcee.backends.HDFBackend(str(tmp_path / "emcee.h5"), name=GROUP))
    run(ChunkedHDFBackend(tmp_path / "ours.h5"))
    (theirs, their_attrs), (ours, our_attrs) = (stored(tmp_path / p)
                                                for p in ("emcee.h5", "ours.h5"))
    assert sorted(ours) == sorted(theirs), CHANGED
    assert sorted(our_attrs) == sorted(their_attrs), CHANGED
    for name in theirs:
        np.testing.assert_array_equal(ours[name], theirs[name], err_msg=f"{name}: {CHANGED}")
    for name, value in their_attrs.items():
        np.testing.assert_array_equal(our_attrs[name], value, err_msg=f"{name}: {CHANGED}")
    assert our_attrs["iteration"] == 80


def test_emcee_reads_the_file_and_resumes_the_generator(tmp_path):
    path = tmp_path / "ours.h5"
    last = run(ChunkedHDFBackend(path))
    reader = emcee.backends.HDFBackend(str(path), name=GROUP, read_only=True)
    assert reader.iteration == 80 and reader.shape == (8, 2)
    np.testing.assert_array_equal(reader.get_chain()[-1], last.coords)
    resumed = reader.get_last_sample().random_state
    for a, b in zip(resumed, last.random_state, strict=True):
        np.testing.assert_array_equal(a, b)


def test_unflushed_steps_are_not_in_the_file(tmp_path):
    backend = ChunkedHDFBackend(tmp_path / "c.h5")
    sampler = emcee.EnsembleSampler(8, 2, log_prob, vectorize=True, backend=backend)
    sampler.run_mcmc(np.random.default_rng(1).standard_normal((8, 2)), 10, progress=False)
    assert backend.iteration == 0
    backend.flush()
    assert backend.iteration == 10


def test_blobs_are_refused(tmp_path):
    def with_blob(z):  # one walker
        return log_prob(z), 0.0

    backend = ChunkedHDFBackend(tmp_path / "b.h5")
    sampler = emcee.EnsembleSampler(8, 2, with_blob, backend=backend)
    with pytest.raises(ValueError, match="no blobs"):
        sampler.run_mcmc(np.random.default_rng(1).standard_normal((8, 2)), 5, progress=False)


def test_make_backend_checks_the_stored_seed(tmp_path):
    assert isinstance(make_backend(None, 1), emcee.backends.Backend)
    path = tmp_path / "sub" / "s.h5"
    backend = make_backend(path, 4)
    backend.reset(8, 2)
    with backend.open("a") as f:
        f[GROUP].attrs["sgdstat_seed"] = 4
    assert make_backend(path, 4).initialized
    with pytest.raises(ValueError, match="seed 4, not 5"):
        make_backend(path, 5)
