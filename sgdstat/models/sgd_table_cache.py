"""The SGD G1 table on disk and in the process: the versioned cache file, built once by
concurrent jobs, and the process-wide default table behind :func:`sgd_G1_smooth`.

The table is cached on disk (:func:`sgdstat.cache.cache_dir`: ``$SGDSTAT_CACHE_DIR``, else
the user cache folder, ``$XDG_CACHE_HOME/sgdstat/`` or ``~/.cache/sgdstat/`` on Linux) as
an ``.npz`` file whose version key holds :data:`TABLE_FORMAT_VERSION`, the build
parameters and a digest of the exact G1 source. A missing, stale or unreadable file is
rebuilt; writes go to a temporary file renamed into place, under an advisory lock so that
concurrent jobs build it once.

The version key (:attr:`sgdstat.models.sgd_table.G1Table.key`) holds
:data:`~sgdstat.models.sgd_table.TABLE_FORMAT_VERSION`, the build parameters and a digest
of the exact G1 source, so a table made stale by an edit is rebuilt.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import tempfile
import threading
import warnings
from pathlib import Path
from typing import Callable

import numpy as np

from sgdstat.backend import NUMPY
from sgdstat.cache import build_lock, cache_dir
from sgdstat.models.sgd_table import DEFAULT_SPEC, G1Table, TableSpec, _version_key, build_table

__all__ = ["load_or_build", "get_table", "sgd_G1_smooth"]


def _cache_path(key: str) -> Path:
    """Cache file of a version key: named by format, spec and exact-G1 *name*.

    The source digest of the exact G1 is left out of the name, so a table made stale by
    an edit of :mod:`sgdstat.models.sgd` is rebuilt in place (the key inside the file no
    longer matches) instead of accumulating files.
    """
    fields = json.loads(key)
    fields["exact"] = fields["exact"]["name"]
    digest = hashlib.sha256(json.dumps(fields, sort_keys=True).encode()).hexdigest()[:16]
    return cache_dir() / f"sgd_g1_table_v{fields['format']}_{digest}.npz"


def _load(path: Path, key: str) -> G1Table | None:
    """The table stored at ``path`` if it is readable and has the expected key."""
    try:
        with np.load(path, allow_pickle=False) as f:
            if str(f["key"]) != key:
                return None
            table = G1Table((f["knots_u"], f["knots_la"], f["knots_p"]), f["coef"], key)
    except Exception:  # any unreadable or inconsistent file is rebuilt
        return None
    if not np.all(np.isfinite(table.coef)):
        return None
    return table


def _save(table: G1Table, path: Path) -> None:
    """Write atomically: temporary file in the same directory, then ``os.replace``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(
                fh,
                key=np.array(table.key),
                knots_u=table.knots[0],
                knots_la=table.knots[1],
                knots_p=table.knots[2],
                coef=table.coef,
            )
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)  # mkstemp makes it private; the cache is shared by jobs
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def load_or_build(spec: TableSpec = DEFAULT_SPEC, exact: Callable | None = None) -> G1Table:
    """Load the cached table for ``(spec, exact)``, building and caching it if needed.

    Parameters
    ----------
    spec : TableSpec, optional
    exact : callable, optional
        As in :func:`build_table`.

    Returns
    -------
    G1Table
    """
    key = _version_key(spec, exact)
    path = _cache_path(key)
    table = _load(path, key)
    if table is not None:
        return table
    with build_lock(path):
        table = _load(path, key)  # another process may have built it meanwhile
        if table is None:
            table = build_table(spec, exact)
            try:
                _save(table, path)
            except OSError as exc:
                warnings.warn(f"SGD G1 table not cached at {path}: {exc}", stacklevel=2)
    return table


_TABLE: G1Table | None = None
_TABLE_LOCK = threading.Lock()


def get_table() -> G1Table:
    """The process-wide default table (loaded from or built into the cache once).

    Returns
    -------
    G1Table
    """
    global _TABLE
    with _TABLE_LOCK:
        if _TABLE is None:
            _TABLE = load_or_build()
        return _TABLE


def sgd_G1_smooth(theta, alpha, p, *, xp=NUMPY):
    """Smooth SGD masking term from the default table: ``get_table().g1(...)``.

    Parameters
    ----------
    theta, alpha, p, xp
        As in :meth:`G1Table.g1`.

    Returns
    -------
    G1 : ndarray or CasADi column
    """
    return get_table().g1(theta, alpha, p, xp=xp)
