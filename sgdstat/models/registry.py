"""The registry of fitted models: one :class:`~sgdstat.models.spec.ModelSpec` per model.

Everything that depends on which models exist reads it here, when it is used: the fit's
parameter spaces and start design, the priors, the synthetic generator, the command line's
choices, the workflow's wildcards, the figures' styles and the derived quantities of the
tables and reports. Adding a model is a module in :mod:`sgdstat.models.specs` (its lobe and
``SPEC``) and its entry in :data:`MODELS`; ``tests/unit/test_model_registry.py`` checks
that every consumer follows, and that the workflow schema's model enums equal
:func:`names`.
"""

from __future__ import annotations

from sgdstat.models.spec import SHARED_PRIORS, ModelSpec
from sgdstat.models.specs import beckmann, ggx, sgd

__all__ = ["MODELS", "names", "get_model", "model_priors"]

MODELS: dict[str, ModelSpec] = {s.name: s for s in (sgd.SPEC, beckmann.SPEC, ggx.SPEC)}
"""Model name to spec, in the order models are listed (tables, figures, choices)."""


def names() -> tuple[str, ...]:
    """The registered model names, in :data:`MODELS` order."""
    return tuple(MODELS)


def get_model(name) -> ModelSpec:
    """The spec of model ``name`` (case-insensitive; a spec is returned as is).

    Raises
    ------
    ValueError
        If ``name`` is not registered (the message lists the registered names).
    """
    if isinstance(name, ModelSpec):
        return name
    key = str(name).lower()
    if key not in MODELS:
        raise ValueError(f"unknown model {name!r}; valid names: {', '.join(sorted(MODELS))}")
    return MODELS[key]


def model_priors() -> dict[str, dict]:
    """Default priors of every model parameter, by name: :data:`SHARED_PRIORS` and each
    registered lobe's (a parameter name shared by two lobes, such as ``alpha``, must have
    one prior).

    Raises
    ------
    ValueError
        If two models give one parameter name different priors.
    """
    out = {k: dict(v) for k, v in SHARED_PRIORS.items()}
    owner = {}
    for spec in MODELS.values():
        for name, prior in spec.priors.items():
            if name in owner and dict(prior) != out[name]:
                raise ValueError(f"models {owner[name]} and {spec.name} give parameter "
                                 f"{name!r} different priors")
            owner.setdefault(name, spec.name)
            out[name] = dict(prior)
    return out
