"""emcee HDF5 backend that writes a chunk of steps per file opening.

The file layout is emcee's (group :data:`GROUP`, or ``mcmc_<n>`` for a run sampled again
with a subsample of ``n`` after a failed exactness check: datasets ``chain``,
``log_prob``, ``accepted``, attributes ``iteration``, ``random_state_*``, ``nwalkers``,
``ndim``, ``has_blobs``), readable with ``emcee.backends.HDFBackend(path, name="mcmc",
read_only=True)``, plus ``sgdstat_*`` attributes (the seed, the restarts of split
ensembles) so that a resumed run continues the same way. :class:`ChunkedHDFBackend`
overrides public methods of ``emcee.backends.HDFBackend`` only;
``tests/unit/test_posterior_hdf_backend.py`` checks that it writes what emcee's own
backend writes for the same run, so a change of emcee's backend protocol or layout fails
there, naming the installed emcee.
"""

from __future__ import annotations

from pathlib import Path

import emcee
import numpy as np

__all__ = ["GROUP", "ChunkedHDFBackend", "make_backend", "read_attrs", "write_attrs"]

GROUP = "mcmc"
"""HDF5 group of a channel's run."""


class ChunkedHDFBackend(emcee.backends.HDFBackend):
    """emcee ``HDFBackend`` that buffers steps in memory and writes them on :meth:`flush`.

    emcee's backend opens the file on every step (about 10 ms each here) and its per-step
    check of the state opens it three more times (shape, blob flag, iteration: about
    1.4 ms per step together, as much as the rest of a step). This one keeps the shape
    and blob flag, constant between resets, after one read, checks each step in memory
    (these chains never carry blobs) and writes one chunk per file opening. An
    interruption loses at most the unflushed steps, and the stored generator state always
    belongs to the last stored step, so resuming stays exact.

    Parameters
    ----------
    filename : str or Path
    name : str, optional
        HDF5 group (default :data:`GROUP`).
    """

    def __init__(self, filename, name: str = GROUP):
        super().__init__(str(filename), name=name)
        self._buffer = []
        self._meta = None  # (nwalkers, ndim, has_blobs) as stored

    def reset(self, nwalkers, ndim):
        super().reset(nwalkers, ndim)
        self._meta = None

    def _stored_meta(self):
        if self._meta is None:
            with self.open() as f:
                attrs = f[self.name].attrs
                self._meta = (int(attrs["nwalkers"]), int(attrs["ndim"]),
                              bool(attrs["has_blobs"]))
        return self._meta

    @property
    def shape(self):
        return self._stored_meta()[:2]

    def has_blobs(self):
        return self._stored_meta()[2]

    def save_step(self, state, accepted):
        """Buffer one step (``state.coords array[nwalkers, ndim]``, ``state.log_prob`` and
        ``accepted`` ``array[nwalkers]``); :class:`ValueError` on blobs or other shapes."""
        if state.blobs is not None or self.has_blobs():
            raise ValueError("sgdstat's chains carry no blobs")
        nwalkers, ndim = self.shape
        step = (np.array(state.coords), np.array(state.log_prob), np.array(accepted))
        shapes = tuple(a.shape for a in step)
        if shapes != ((nwalkers, ndim), (nwalkers,), (nwalkers,)):
            raise ValueError(f"step of shapes {shapes} (coords, log_prob, accepted) for an "
                             f"ensemble of {nwalkers} walkers in {ndim} dimensions")
        self._buffer.append((*step, state.random_state))

    def flush(self):
        """Write the buffered steps to the file (one opening)."""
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


def make_backend(path, seed: int, name: str = GROUP):
    """In-memory emcee backend (``path`` None) or a :class:`ChunkedHDFBackend` of ``path``.

    Raises
    ------
    ValueError
        If the file holds a run of group ``name`` started with another seed (attribute
        ``sgdstat_seed``).
    """
    if path is None:
        return emcee.backends.Backend()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    backend = ChunkedHDFBackend(path, name)
    if backend.initialized:
        stored = read_attrs(backend).get("sgdstat_seed")
        if stored is not None and int(stored) != int(seed):
            raise ValueError(f"{path} was started with seed {stored}, not {seed}")
    return backend


def read_attrs(backend) -> dict:
    """The ``sgdstat_*`` attributes stored with the run (kept on the object in memory)."""
    if not hasattr(backend, "filename"):
        return dict(getattr(backend, "sgdstat_attrs", {}))
    with backend.open() as f:
        attrs = f[backend.name].attrs
        return {k: attrs[k] for k in attrs if k.startswith("sgdstat_")}


def write_attrs(backend, **values) -> None:
    """Store ``sgdstat_<key>`` attributes with the run (kept on the object in memory)."""
    if not hasattr(backend, "filename"):
        backend.sgdstat_attrs = {**getattr(backend, "sgdstat_attrs", {}),
                                 **{f"sgdstat_{k}": v for k, v in values.items()}}
        return
    with backend.open("a") as f:
        for k, v in values.items():
            f[backend.name].attrs[f"sgdstat_{k}"] = v
