"""The seed's importance-sampling proposal of a sphere render.

:class:`SeedProposal` is the importance sampling of Bagher et al. (2012, supplemental),
built from :mod:`sgdstat.models.sampling`, as one mixture for the three channels of a
render, optionally made defensive (Hesterberg 1995). Directions are unit vectors of a
pixel's local shading frame (normal ``(0, 0, 1)``), densities per solid angle (1/sr).
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

from sgdstat.models.distributions import get_distribution
from sgdstat.models.ggx import ggx_D
from sgdstat.models.sampling import sample_cosine_hemisphere, sample_ggx_normals

__all__ = ["SeedProposal"]


class SeedProposal:
    """The seed's importance sampling, one proposal for the three channels of a render.

    Bagher et al. (2012), supplemental, "Importance sampling", as implemented by
    :mod:`sgdstat.models.sampling`: with probability ``p_spec = rho_s / (rho_d + rho_s)``
    a microfacet normal ``m`` from ``D_GGX(m) cos theta_m`` with the distribution's
    roughness (:func:`~sgdstat.models.sampling.sample_ggx_normals`) mirrored about ``m``,
    otherwise a cosine-weighted direction
    (:func:`~sgdstat.models.sampling.sample_cosine_hemisphere`). The channels have
    their own ``p_spec`` and roughness, so the proposal of a render is the equal mixture
    of the three channels' proposals; its density is::

        q(w) = sum_c (1/3) p_spec_c D_GGX(h; r_c) cos theta_h / (4 v.h) + p_diff cos theta_w / pi

    with ``h = (v + w)/|v + w|`` and ``p_diff = 1 - sum_c p_spec_c / 3``. Normals with
    ``v . m <= 0`` do not give a reflection; such samples are returned below the horizon
    (they contribute 0) and ``q`` is the density of the others.

    With ``defensive = d > 0`` the proposal is the defensive mixture (Hesterberg 1995)
    ``(1 - d) q + d (q_1 + ... + q_K + q_cos) / (K + 1)`` of the above with GGX lobes of
    the fixed roughnesses ``defensive_roughness`` (``q_k``) and the cosine lobe: its
    weights stay bounded where a measured BRDF reflects outside the fitted lobe.

    Parameters
    ----------
    model : str
        ``"sgd"``, ``"beckmann"`` or ``"ggx"`` (gives the roughness parameter name).
    params : sequence of 3 mappings
        Per-channel parameters (``rho_d``, ``rho_s`` and the roughness are used).
    defensive : float, optional
        Probability ``d`` of the defensive components, in ``[0, 1]``. 0 (default) is the
        seed's recipe (fitted models); the measured-data render uses 0.5.
    defensive_roughness : sequence of float, optional
        GGX roughnesses of the defensive lobes (default ``(0.05, 0.25)``: a glossy halo
        and a broad lobe).

    Attributes
    ----------
    p_lobe : ndarray, shape (L,)
        Probabilities of the specular lobes (the three channels, then the defensive ones).
    roughness : ndarray, shape (L,)
        Their GGX roughnesses.
    p_diffuse : float
        Probability of the cosine lobe, ``1 - sum(p_lobe)``.

    Raises
    ------
    ValueError
        If ``rho_d`` or ``rho_s`` is not finite, a channel has ``rho_d + rho_s <= 0``, a
        roughness is not positive (or not finite) where ``p_spec > 0``, or ``defensive``
        is outside ``[0, 1]``.
    """

    def __init__(
        self,
        model: str,
        params: Sequence[Mapping[str, float]],
        *,
        defensive: float = 0.0,
        defensive_roughness: Sequence[float] = (0.05, 0.25),
    ):
        if len(params) != 3:
            raise ValueError(f"need 3 parameter dictionaries (R, G, B), got {len(params)}")
        if not 0.0 <= defensive <= 1.0:
            raise ValueError(f"defensive must be in [0, 1], got {defensive!r}")
        name = get_distribution(model).roughness_name
        rho_d = np.array([float(p["rho_d"]) for p in params])
        rho_s = np.array([float(p["rho_s"]) for p in params])
        if not np.all(np.isfinite(np.concatenate([rho_d, rho_s]))):
            raise ValueError("rho_d and rho_s must be finite")
        if np.any(rho_d + rho_s <= 0):
            raise ValueError("rho_d + rho_s must be positive in every channel")
        p_spec = rho_s / (rho_d + rho_s)
        rough = np.array([float(p[name]) for p in params])
        if np.any((p_spec > 0) & ~((rough > 0) & np.isfinite(rough))):
            raise ValueError(f"roughness {name!r} must be positive where rho_s > 0")
        extra = np.asarray(defensive_roughness, dtype=float) if defensive > 0 else np.zeros(0)
        if np.any(~(extra > 0)):
            raise ValueError("defensive roughnesses must be positive")
        share = defensive / (extra.size + 1)
        self.p_lobe = np.concatenate([(1.0 - defensive) * p_spec / 3.0, np.full(extra.size, share)])
        self.roughness = np.concatenate([np.where(p_spec > 0, rough, 1.0), extra])
        self.p_diffuse = 1.0 - float(np.sum(self.p_lobe))

    def sample(self, v, u):
        """Draw directions.

        Parameters
        ----------
        v : array_like, shape (..., 3)
            Unit view directions (upper hemisphere), broadcast against ``u``.
        u : array_like, shape (..., 3)
            Uniforms in ``[0, 1)``: two for the direction, one for the lobe choice.

        Returns
        -------
        w : ndarray, shape (..., 3)
            Unit directions; failed specular samples are ``(0, 0, -1)``.
        """
        u = np.asarray(u, dtype=float)
        v = np.broadcast_to(np.asarray(v, dtype=float), u.shape)
        n_lobes = self.p_lobe.size
        lobe = np.searchsorted(np.cumsum(self.p_lobe), u[..., 2], side="right")  # n_lobes: cosine
        spec = lobe < n_lobes
        m, _ = sample_ggx_normals(
            self.roughness[np.minimum(lobe, n_lobes - 1)], u[..., 0], u[..., 1]
        )
        vm = np.sum(v * m, axis=-1, keepdims=True)
        w_spec = np.where(vm > 0, 2.0 * vm * m - v, np.array([0.0, 0.0, -1.0]))
        return np.where(spec[..., None], w_spec, sample_cosine_hemisphere(u[..., 0], u[..., 1]))

    def pdf(self, w, v):
        """Solid-angle density of :meth:`sample` at ``w`` (1/sr), shape (...).

        Parameters
        ----------
        w, v : array_like, shape (..., 3)
            Unit directions (broadcastable); 0 where ``w`` is below the horizon.
        """
        w = np.asarray(w, dtype=float)
        v = np.asarray(v, dtype=float)
        hv = w + v
        norm = np.linalg.norm(hv, axis=-1, keepdims=True)
        h = hv / np.where(norm > 0, norm, 1.0)
        vh = np.sum(v * h, axis=-1)
        cos_h = h[..., 2]
        ok = (w[..., 2] > 0) & (vh > 0) & (cos_h > 0)
        theta_h = np.arctan2(np.hypot(h[..., 0], h[..., 1]), cos_h)
        q_m = sum(
            pc * ggx_D(theta_h, r)
            for pc, r in zip(self.p_lobe, self.roughness, strict=True)
            if pc > 0
        )
        q_spec = np.where(ok, q_m * cos_h / (4.0 * np.where(ok, vh, 1.0)), 0.0)
        return np.where(w[..., 2] > 0, q_spec + self.p_diffuse * w[..., 2] / np.pi, 0.0)
