"""Fitted Cook-Torrance models as render materials.

:class:`AnalyticBRDF` evaluates one model's red, green and blue channels on local
direction pairs (the channels' parameters stacked on a last axis of size 3, BRDF in 1/sr),
:func:`rgb_geometry` is the :class:`~sgdstat.models.cook_torrance.Geometry` of Rusinkiewicz
angles that broadcasts against those stacked parameters, and :func:`analytic_material`
pairs a fit with its seed proposal (:class:`~sgdstat.render.proposal.SeedProposal`).

The BRDF is evaluated by a compiled loop over the samples, the three channels together
(:mod:`sgdstat.render.brdf_kernel`, ``engine="compiled"``), or by NumPy
(``engine="symbolic"``); ``engine="auto"`` takes the compiled route when a C compiler
works. Both start from the same :class:`~sgdstat.models.cook_torrance.Geometry` and agree
to rounding.
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

from sgdstat.backend import NUMPY
from sgdstat.geometry import half_diff_above
from sgdstat.models.cook_torrance import Geometry, brdf_at
from sgdstat.render.brdf_kernel import compiled_brdf
from sgdstat.render.material import Material
from sgdstat.render.proposal import SeedProposal

__all__ = ["AnalyticBRDF", "rgb_geometry", "analytic_material"]


class AnalyticBRDF:
    """Cook-Torrance BRDF of one fitted model, with per-channel parameters.

    Parameters
    ----------
    model : str
        ``"sgd"``, ``"beckmann"`` or ``"ggx"``.
    params : sequence of 3 mappings
        Parameter dictionaries of the red, green and blue channels (keys of the model, see
        ``docs/ARCHITECTURE.md``), float values.
    engine : {"auto", "compiled", "symbolic"}, optional
        ``"compiled"``: the three channels in one compiled C loop
        (:mod:`sgdstat.render.brdf_kernel`, needs a C compiler); ``"symbolic"``: NumPy;
        ``"auto"`` (default): compiled when a compiler works, else NumPy with a warning.
        The two agree to rounding (1e-12 relative).

    Attributes
    ----------
    engine : str
        The route used, ``"compiled"`` or ``"symbolic"``.

    Notes
    -----
    Calling the object evaluates :func:`sgdstat.models.cook_torrance.brdf` on the
    Rusinkiewicz angles of :func:`sgdstat.geometry.half_diff_above`, with the three
    channels' parameters stacked on a last axis of size 3.

    Raises
    ------
    ValueError
        For other than 3 parameter dictionaries, different keys, non-finite values or an
        unknown engine.
    KernelUnavailable
        With ``engine="compiled"`` and no working C compiler.
    """

    def __init__(self, model: str, params: Sequence[Mapping[str, float]], *,
                 engine: str = "auto"):
        if len(params) != 3:
            raise ValueError(f"need 3 parameter dictionaries (R, G, B), got {len(params)}")
        self.model = model
        self.params = [dict(p) for p in params]
        keys = self.params[0].keys()
        if any(p.keys() != keys for p in self.params):
            raise ValueError("the three channels must have the same parameter names")
        self._stacked = {k: np.array([float(p[k]) for p in self.params]) for k in keys}
        if not all(np.all(np.isfinite(v)) for v in self._stacked.values()):
            raise ValueError(f"{model} parameters must be finite, got {self.params}")
        self._compiled = compiled_brdf(model, 3, engine)
        self.engine = "symbolic" if self._compiled is None else "compiled"

    def __call__(self, wi, wo):
        """BRDF in 1/sr, shape (..., 3), of unit local direction pairs (shape (..., 3))."""
        return self.at_angles(*half_diff_above(wi, wo))

    def at_angles(self, above, theta_h, theta_d, phi_d):
        """BRDF in 1/sr, shape (..., 3), from :func:`~sgdstat.geometry.half_diff_above`."""
        return self.at_geometry(above, rgb_geometry(theta_h, theta_d, phi_d))

    def at_geometry(self, above, geometry):
        """BRDF in 1/sr, shape (..., 3), from the ``above`` mask of
        :func:`~sgdstat.geometry.half_diff_above` and :func:`rgb_geometry` of its angles."""
        if self._compiled is not None:
            return self._compiled(self._stacked, geometry, above)
        return np.where(above[..., None], brdf_at(self.model, self._stacked, geometry), 0.0)


def rgb_geometry(theta_h, theta_d, phi_d):
    """NumPy :class:`~sgdstat.models.cook_torrance.Geometry` of Rusinkiewicz angles (radians,
    shape (...)) with a last axis of size 1 that broadcasts against the stacked R, G, B
    parameters of :class:`AnalyticBRDF`."""
    return Geometry(theta_h[..., None], theta_d[..., None], phi_d[..., None], NUMPY)


def analytic_material(
    model: str, params: Sequence[Mapping[str, float]], name: str = "", *, engine: str = "auto"
) -> Material:
    """A fitted Cook-Torrance model with the seed's importance sampling as its proposal.

    Parameters
    ----------
    model : str
        ``"sgd"``, ``"beckmann"`` or ``"ggx"``.
    params : sequence of 3 mappings
        Per-channel parameter dictionaries (R, G, B).
    name : str, optional
        Label (default: ``model``).
    engine : {"auto", "compiled", "symbolic"}, optional
        Evaluation route of the BRDF (see :class:`AnalyticBRDF`).

    Returns
    -------
    Material
        ``AnalyticBRDF(model, params, engine=engine)`` with ``SeedProposal(model, params)``.
    """
    brdf = AnalyticBRDF(model, params, engine=engine)
    return Material(brdf, SeedProposal(model, params), name or model)
