"""The material of a sphere render: a BRDF and the importance-sampling proposal that renders it.

Directions are unit vectors of the local shading frame (normal ``(0, 0, 1)``, see
:mod:`sgdstat.render.sphere`); BRDF values are in 1/sr with a last axis of size 3 (R, G,
B); proposal densities are per solid angle (1/sr).
"""

from __future__ import annotations

from typing import Any, Callable

__all__ = ["Material"]


class Material:
    """A BRDF to render: evaluation in the local frame plus an importance-sampling proposal.

    Parameters
    ----------
    evaluate : callable
        ``evaluate(wi, wo) -> f`` with unit local directions of shape (..., 3) and the
        BRDF in 1/sr of shape (..., 3) (R, G, B), 0 below the horizon.
    proposal : object
        Has ``sample(wo, u) -> wi`` (``u`` uniforms of shape (..., 3), ``wi`` shape
        (..., 3)) and ``pdf(wi, wo) -> p`` (solid-angle density in 1/sr, shape (...)).
    name : str, optional
        Label used in file names and tables.
    """

    def __init__(self, evaluate: Callable, proposal: Any, name: str = ""):
        self.evaluate = evaluate
        self.proposal = proposal
        self.name = name
