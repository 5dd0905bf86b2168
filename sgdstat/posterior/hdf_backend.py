"""emcee HDF5 backend that writes a chunk of steps per file opening.

The sampler stores each run in emcee's HDF5 layout (group :data:`GROUP`, or another name
for a run with a larger subsample after a failed exactness check), readable with
``emcee.backends.HDFBackend(path, name=..., read_only=True)``, plus ``sgdstat_*``
attributes (the seed, the restarts of split ensembles) so that a resumed run continues
the same way.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["GROUP", "chunked_hdf_backend", "make_backend", "read_attrs", "write_attrs"]

GROUP = "mcmc"
"""HDF5 group of the first run of a channel."""


def chunked_hdf_backend(path, name: str = GROUP):
    """emcee ``HDFBackend`` that buffers steps in memory and writes them on ``flush()``.

    emcee's backend opens the file on every step (about 10 ms each here); this one
    writes one chunk per file opening. emcee's per-step check of the state reads the
    ensemble's shape, blob flag and iteration, each by opening the file (about 1.4 ms per
    step together, as much as the rest of a step); the first two are constant between
    resets, so they are read once and kept, and the blob check needs no iteration because
    these chains never carry blobs. The file layout is emcee's, readable with
    ``emcee.backends.HDFBackend(path, name=name, read_only=True)``; an interruption
    loses at most the unflushed steps, and the stored generator state always belongs to
    the last stored step, so resuming stays exact.
    """
    import emcee

    class ChunkedHDFBackend(emcee.backends.HDFBackend):
        def __init__(self, filename):
            super().__init__(filename, name=name)
            self._buffer = []
            self._meta = None  # (nwalkers, ndim, has_blobs) as stored

        def reset(self, nwalkers, ndim):
            super().reset(nwalkers, ndim)
            self._meta = None

        def _stored_meta(self):
            if self._meta is None:
                with self.open() as f:
                    attrs = f[self.name].attrs
                    self._meta = (attrs["nwalkers"], attrs["ndim"], attrs["has_blobs"])
            return self._meta

        @property
        def shape(self):
            return self._stored_meta()[:2]

        def has_blobs(self):
            return self._stored_meta()[2]

        def _check_blobs(self, blobs):  # emcee's reads the file's iteration at every step
            if blobs is not None or self.has_blobs():
                raise ValueError("sgdstat's chains carry no blobs")

        def save_step(self, state, accepted):
            self._check(state, accepted)
            self._buffer.append(
                (
                    np.array(state.coords),
                    np.array(state.log_prob),
                    np.array(accepted),
                    state.random_state,
                )
            )

        def flush(self):
            if not self._buffer:
                return
            with self.open("a") as f:
                g = f[self.name]
                it = g.attrs["iteration"]
                k = len(self._buffer)
                g["chain"][it : it + k] = np.stack([b[0] for b in self._buffer])
                g["log_prob"][it : it + k] = np.stack([b[1] for b in self._buffer])
                g["accepted"][:] += np.sum([b[2] for b in self._buffer], axis=0)
                for i, v in enumerate(self._buffer[-1][3]):
                    g.attrs[f"random_state_{i}"] = v
                g.attrs["iteration"] = it + k
            self._buffer = []

    return ChunkedHDFBackend(str(path))


def make_backend(path, seed: int, name: str = GROUP):
    """In-memory emcee backend (``path`` None) or :func:`chunked_hdf_backend` of ``path``.

    Raises
    ------
    ValueError
        If the file holds a run of group ``name`` started with another seed.
    """
    import emcee

    if path is None:
        return emcee.backends.Backend()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    backend = chunked_hdf_backend(path, name)
    if backend.initialized:
        stored = read_attrs(backend).get("sgdstat_seed")
        if stored is not None and int(stored) != int(seed):
            raise ValueError(f"{path} was started with seed {stored}, not {seed}")
    return backend


def read_attrs(backend) -> dict:
    """The ``sgdstat_*`` attributes stored with the run (empty in memory)."""
    if not hasattr(backend, "filename"):
        return dict(getattr(backend, "sgdstat_attrs", {}))
    with backend.open() as f:
        return {k: f[backend.name].attrs[k] for k in f[backend.name].attrs
                if k.startswith("sgdstat_")}


def write_attrs(backend, **values) -> None:
    """Store ``sgdstat_<key>`` attributes with the run (kept on the object in memory)."""
    if not hasattr(backend, "filename"):
        backend.sgdstat_attrs = {**getattr(backend, "sgdstat_attrs", {}),
                                 **{f"sgdstat_{k}": v for k, v in values.items()}}
        return
    with backend.open("a") as f:
        for k, v in values.items():
            f[backend.name].attrs[f"sgdstat_{k}"] = v
