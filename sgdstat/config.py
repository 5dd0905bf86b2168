"""The workflow configuration's schema, shipped with the package: the one home of defaults.

``config.schema.yaml`` (package data) names every key of ``config/config.yaml``, its allowed
values and its default; ``workflow/schemas/config.schema.yaml``, which Snakemake validates
the configuration against, links to it. The library functions and command-line options
that a key sets take their defaults from :data:`DEFAULTS`, so the library, the command line
and the workflow cannot disagree.
"""

from __future__ import annotations

from importlib import resources
from types import MappingProxyType

import yaml

__all__ = ["SCHEMA", "DEFAULTS"]


def _load():
    loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
    text = resources.files("sgdstat").joinpath("config.schema.yaml").read_text()
    return yaml.load(text, Loader=loader)


def _frozen(value):
    if isinstance(value, dict):
        return MappingProxyType({k: _frozen(v) for k, v in value.items()})
    if isinstance(value, list):
        return tuple(_frozen(v) for v in value)
    return value


def _defaults(node):
    """The defaults of a schema node: its own, or its properties' (nested sections)."""
    if "properties" in node:
        return {k: _defaults(v) for k, v in node["properties"].items()
                if "default" in v or "properties" in v}
    return node["default"]


_SCHEMA = _load()

SCHEMA = _frozen(_SCHEMA)
"""The schema (read-only)."""

DEFAULTS = _frozen(_defaults(_SCHEMA))
"""Every default of the schema, by section and key (read-only; lists as tuples), e.g.
``DEFAULTS["posterior"]["subsample"]``."""
