"""Re-exports of a package imported on first access (PEP 562), so that importing one
submodule does not import its siblings' dependencies."""

from __future__ import annotations

import importlib


def lazy_exports(package: str, sources: dict[str, str]):
    """A module ``__getattr__`` that imports ``package.<sources[name]>`` for ``name``.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    sources : dict of str to str
        Exported name to the submodule (relative name) that defines it.
    """

    def __getattr__(name):
        if name in sources:
            return getattr(importlib.import_module(f"{package}.{sources[name]}"), name)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    return __getattr__
