"""sgdstat's on-disk caches: their folder and the lock under which an entry is built.

The G1 table (:mod:`sgdstat.models.sgd_table_cache`) and the compiled kernels
(:mod:`sgdstat.fit.cbuild`) are built once per machine and shared by every job; each
entry is built under :func:`build_lock` and moved into place by an atomic rename.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

import platformdirs

__all__ = ["cache_dir", "build_lock"]


def cache_dir() -> Path:
    """Directory of sgdstat's on-disk caches (G1 tables, compiled kernels).

    ``$SGDSTAT_CACHE_DIR`` when set, else the platform's user cache folder
    (``platformdirs.user_cache_path``): on Linux ``$XDG_CACHE_HOME/sgdstat``, default
    ``~/.cache/sgdstat``.
    """
    env = os.environ.get("SGDSTAT_CACHE_DIR")
    return Path(env) if env else platformdirs.user_cache_path("sgdstat", appauthor=False)


@contextlib.contextmanager
def build_lock(path: Path):
    """Advisory inter-process lock on ``<path>.lock`` (``fcntl.flock``).

    Where the lock cannot be taken (no ``fcntl``, unwritable directory, a file system
    without locks) it does nothing: an atomic rename of the result keeps concurrent builders
    correct, they only duplicate work.
    """
    try:
        import fcntl

        path.parent.mkdir(parents=True, exist_ok=True)
        fh = open(path.with_name(path.name + ".lock"), "a")
    except (ImportError, OSError):
        yield
        return
    try:
        with contextlib.suppress(OSError):
            fcntl.flock(fh, fcntl.LOCK_EX)
        yield
    finally:
        fh.close()  # closing releases the lock
