"""Compiling C sources to shared libraries, cached by a digest of what was compiled.

Used by the compiled kernels (:mod:`sgdstat.fit.kernel`, :mod:`sgdstat.fit.simd`). The C
compiler is ``$CC`` (default ``gcc``, else ``cc``); libraries are cached under
``<cache_dir>/kernels/`` (:func:`sgdstat.cache.cache_dir`).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import threading
import warnings
from pathlib import Path

__all__ = ["ENGINES", "FLAGS", "KernelUnavailable", "check_engine", "compile_source",
           "compiled_or_none", "compiler"]

ENGINES = ("auto", "compiled", "symbolic")
"""How a likelihood is evaluated, in the fit and in the sampler (``fit.engine``,
``posterior.engine`` of the configuration), and the fitted BRDFs in the renders
(``render.engine``):

``"compiled"``
    Generated C, compiled once per machine (needs a C compiler): the fit's objective with
    its exact derivatives (:mod:`sgdstat.fit.kernel`), the sampler's log-likelihood
    batched over walkers (:mod:`sgdstat.fit.batch_kernel`) and the renders' BRDF of the
    three channels (:mod:`sgdstat.render.brdf_kernel`).
``"symbolic"``
    No compiler: CasADi expressions differentiated by CasADi (the fit's objective, the
    sampler's derivatives), the NumPy log-likelihood for the sampler's walkers and the
    NumPy BRDF in the renders; slower.
``"auto"``
    ``"compiled"`` when a C compiler works, otherwise ``"symbolic"`` with a warning.
"""

_RENAMED = {"numpy": "symbolic"}


def check_engine(engine: str, user: str) -> str:
    """``engine`` if it is one of :data:`ENGINES`; ``user`` (``"fit"``, ``"posterior"``)
    names the caller in the message.

    Raises
    ------
    ValueError
        For an unknown engine, or an old name (``"numpy"``: now ``"symbolic"``).
    """
    if engine in _RENAMED:
        raise ValueError(f"the {user} engine {engine!r} is now called {_RENAMED[engine]!r}")
    if engine not in ENGINES:
        raise ValueError(f"unknown {user} engine {engine!r}; expected one of {ENGINES}")
    return engine

FLAGS = ("-O2", "-fPIC", "-shared", "-ffp-contract=off")
"""Default compiler flags: portable (no ``-march=native``), no FMA contraction."""


class KernelUnavailable(RuntimeError):
    """No working C compiler (or the compile failed): use the symbolic objective."""


def compiler() -> str | None:
    """The C compiler used: ``$CC`` if set, else ``gcc`` or ``cc`` on the PATH, or None."""
    env = os.environ.get("CC")
    if env:
        return shutil.which(env) or env
    return shutil.which("gcc") or shutil.which("cc")


def compile_source(source: str, stem: str, flags=FLAGS, *, libs=("-lm",),
                   cache: bool = True) -> str:
    """Compile C ``source`` to a shared library, or find it in the cache; returns its path.

    The library is cached under ``<cache_dir>/kernels/`` by a digest of the source, the
    compiler, ``flags`` and ``libs`` (built under an advisory lock, then renamed into
    place); a private temporary folder is used when the cache cannot be written, or with
    ``cache=False`` (flags such as ``-march=native`` that name no instruction set must not
    land in a cache that other machines may share).

    Raises
    ------
    KernelUnavailable
        No C compiler, or the compile failed (the message holds the compiler's errors).
    """
    from sgdstat.cache import cache_dir

    cc = compiler()
    if cc is None:
        raise KernelUnavailable("no C compiler found (set $CC or install gcc)")
    command = (*flags, "|", *libs)
    digest = hashlib.sha256("\0".join([source, cc, *command]).encode()).hexdigest()[:20]
    name = f"{stem}_{digest}.so"
    if cache:
        try:
            return _build(cache_dir() / "kernels" / name, source, cc, command, stem)
        except OSError:  # the cache folder cannot be written: a private folder instead
            pass
    return _build(_private_dir() / name, source, cc, command, stem)


_PRIVATE: list = []
_PRIVATE_LOCK = threading.Lock()


def _private_dir() -> Path:
    """This process's own library folder (removed when the interpreter exits)."""
    with _PRIVATE_LOCK:
        if not _PRIVATE:
            _PRIVATE.append(tempfile.TemporaryDirectory(prefix="sgdstat-kernel-"))
        return Path(_PRIVATE[0].name)


def _build(path: Path, source: str, cc: str, command: tuple, stem: str) -> str:
    """Compile ``source`` to ``path`` unless it exists (atomic rename, advisory lock);
    ``command`` is the flags, ``"|"`` and the libraries."""
    from sgdstat.cache import build_lock

    if path.exists():
        return str(path)
    with build_lock(path):
        if path.exists():
            return str(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=path.parent) as work:
            src = os.path.join(work, "kernel.c")
            with open(src, "w") as fh:
                fh.write(source)
            tmp = os.path.join(work, "kernel.so")
            try:
                cut = command.index("|")
                subprocess.run([cc, *command[:cut], src, "-o", tmp, *command[cut + 1:]],
                               check=True, capture_output=True, text=True)
            except (FileNotFoundError, PermissionError, subprocess.CalledProcessError) as exc:
                detail = getattr(exc, "stderr", "") or str(exc)
                raise KernelUnavailable(f"compiling the {stem} kernel with {cc} failed: "
                                        f"{detail.strip()[:500]}") from exc
            os.chmod(tmp, 0o755)
            os.replace(tmp, path)
    return str(path)


_WARNED: set = set()


def compiled_or_none(make, engine: str, fallback: str, stacklevel: int = 2):
    """``make()``, or None when it raises :class:`KernelUnavailable` and ``engine`` is
    ``"auto"`` (one ``RuntimeWarning`` per message: ``"<reason>; <fallback>"``); with
    ``engine == "compiled"`` the error propagates."""
    try:
        return make()
    except KernelUnavailable as exc:
        if engine == "compiled":
            raise
        message = f"{exc}; {fallback}"
        if message not in _WARNED:
            _WARNED.add(message)
            warnings.warn(message, RuntimeWarning, stacklevel=stacklevel + 1)
        return None
