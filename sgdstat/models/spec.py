"""What a fitted model is: :class:`ModelSpec`, one per model, and the shared Cook-Torrance part.

Every model is the Cook-Torrance BRDF of :mod:`sgdstat.models.cook_torrance` with its own
microfacet lobe, so its natural parameters are ``rho_d, rho_s``, the lobe's, then
``F0, F1``. The shared
parameters' bounds and priors are :data:`SHARED_BOUNDS` and :data:`SHARED_PRIORS`; a
:class:`ModelSpec` holds the lobe's. The registered specs are in
:mod:`sgdstat.models.registry`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

from sgdstat.models.distributions import Distribution

__all__ = ["SHARED_BOUNDS", "SHARED_PRIORS", "ModelSpec"]

SHARED_BOUNDS = {
    "rho_d": (0.0, math.inf),
    "rho_s": (0.0, math.inf),
    "F0": (0.0, math.inf),
    "F1": (-1.0, math.inf),
    "F0_minus_F1_max": 1.0,
}
"""Bounds of the shared parameters, natural units, and the Fresnel constraint
``F0 - F1 <= F0_minus_F1_max`` (the seed's constraints)."""

SHARED_PRIORS = {
    "rho_d": {"dist": "halfnormal", "scale": 1.0},
    "rho_s": {"dist": "halfnormal", "scale": 2.0},
    "fresnel": {"f0_max": 10.0, "f_normal_min": -0.1},
}
"""Default priors of the shared parameters (layout of :class:`sgdstat.posterior.priors.Prior`;
``fresnel`` is the joint prior of ``F0, F1``; reasons in ``docs/posterior.md``)."""


@dataclass(frozen=True)
class ModelSpec:
    """Everything the package needs to know about one model, besides its formulas.

    Attributes
    ----------
    distribution : Distribution
        The lobe: name, lobe parameter names, ``D`` and ``G1``.
    bounds : mapping of str to (float, float)
        Bounds of every lobe parameter, natural units (the fit's box).
    log_scale : frozenset of str
        Lobe parameters the fit and the sampler see as ``log x``.
    priors : mapping of str to mapping
        Default prior of every lobe parameter (``{"dist": ..., **params}``).
    start_grid : mapping of str to tuple of float
        The fit's deterministic design of lobe shapes (natural units; its product is
        taken, see :func:`sgdstat.fit.mle.start_points`).
    from_sgd : callable
        ``(alpha, p) -> dict``: lobe parameters that mimic the SGD lobe ``(alpha, p)``
        (:func:`sgdstat.synth.params_from_sgd`).
    style : mapping
        Matplotlib line style of the model in figures.
    derived : mapping of str to callable, optional
        Derived quantities, ``params (mapping of name to array[...]) -> array[...]``,
        reported next to the parameters (SGD: ``K``).
    g1_table : bool, optional
        G1 is the B-spline table over ``(alpha, p)`` (:mod:`sgdstat.models.sgd_table`),
        evaluated outside the compiled kernels' traced formula.
    g1_approximation : bool, optional
        The closed-form G1 approximation ``(lambda, c, k)`` of Bagher et al. 2012 is
        refitted over its posterior (:mod:`sgdstat.g1fit`) and exported to bbm.
    mitsuba : bool, optional
        Mitsuba 3 has this microfacet distribution under the model's name, its ``alpha``
        being the model's roughness parameter (:mod:`sgdstat.export.mitsuba`).
    """

    distribution: Distribution
    bounds: Mapping[str, tuple[float, float]]
    log_scale: frozenset[str]
    priors: Mapping[str, Mapping]
    start_grid: Mapping[str, tuple[float, ...]]
    from_sgd: Callable[[float, float], dict]
    style: Mapping[str, object]
    derived: Mapping[str, Callable] = field(default_factory=dict)
    g1_table: bool = False
    g1_approximation: bool = False
    mitsuba: bool = False

    def __post_init__(self):
        lobe = set(self.lobe_names)
        for what, keys in (("bounds", set(self.bounds)), ("priors", set(self.priors))):
            if keys != lobe:
                raise ValueError(f"{self.name}: {what} must name the lobe parameters "
                                 f"{sorted(lobe)}, got {sorted(keys)}")
        for what, keys in (("log_scale", self.log_scale), ("start_grid", set(self.start_grid))):
            if not set(keys) <= lobe:
                raise ValueError(f"{self.name}: {what} names {sorted(set(keys) - lobe)}, "
                                 "which are not lobe parameters")

    @property
    def name(self) -> str:
        """Lower-case model name."""
        return self.distribution.name

    @property
    def lobe_names(self) -> tuple[str, ...]:
        """The lobe parameters, in order."""
        return self.distribution.lobe_names

    @property
    def param_names(self) -> tuple[str, ...]:
        """``rho_d, rho_s``, the lobe parameters, ``F0, F1``: the order of coordinates."""
        return self.distribution.param_names
