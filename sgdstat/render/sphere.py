"""Orthographic sphere renders of analytic and measured BRDFs.

Camera and sphere
-----------------
A unit sphere seen by an orthographic camera along ``-z`` (world frame of
:mod:`sgdstat.render.lighting`: ``x`` right, ``y`` up, ``z`` towards the camera). Pixel
``(r, c)`` of an ``N x N`` image has its centre at ``x = (c + 1/2) 2/N - 1``,
``y = 1 - (r + 1/2) 2/N``; it sees the sphere where ``x^2 + y^2 < 1``, at normal
``n = (x, y, sqrt(1 - x^2 - y^2))``, and the outgoing (view) direction is ``v = (0, 0, 1)``
for every pixel. Shading happens in a per-pixel local frame with normal ``(0, 0, 1)``
(tangents from Duff et al. 2017), as the BRDF modules expect; isotropic BRDFs do not
depend on the tangent choice. Pixels off the sphere are 0 (black).

Estimators
----------
Point light: ``L_o = f(l, v) E cos(theta_l)`` exactly (no sampling).

Sky environment: ``L_o = int f(w, v) L(w) cos(theta_w) dw`` with ``L = L_sky + L_sun``,
estimated per pixel from ``n_b = spp`` directions drawn from the material's BRDF
proposal (density ``p_b``) and ``n_s = sun_spp`` directions uniform on the sun disc
(density ``p_s``, default ``n_s = spp / 8``: the disc is small and its samples cheap to
use well):

* sky part, BRDF samples only: ``(1/n_b) sum f L_sky cos / p_b``;
* sun part, both sample sets combined by multiple importance sampling with the power
  heuristic (exponent 2; Veach & Guibas 1995, multi-sample form):
  ``sum f L_sun cos n_t p_t / ((n_b p_b)^2 + (n_s p_s)^2)`` over the samples of either
  set ``t`` that fall in the disc. (The balance heuristic is unbiased too, but it gives
  the rare BRDF samples of a diffuse surface that hit the disc a weight of order
  ``1 / n_s`` of the sun term, a heavy right tail at small ``n_s``.) Pixels whose
  tangent plane the disc cannot reach (``n . s <= -sin delta``) skip the disc samples.

Both are unbiased for any proposal that covers the hemisphere, so the proposal changes
the variance only. The proposal of an analytic material is the seed's importance
sampling (Bagher et al. 2012 supplemental, via :mod:`sgdstat.models.sampling`). One
proposal serves the three channels of a render (see
:class:`~sgdstat.render.proposal.SeedProposal`), and :func:`render_spheres` renders
several BRDFs from one proposal's samples: a comparison
(:func:`sgdstat.render.compare.render_comparison`) renders the data and every fit from
the SGD fit's proposal made defensive (``defensive=0.5``), so their Monte Carlo errors
are correlated and their differences carry little noise.

Random numbers come from ``numpy.random.default_rng([seed, chunk])`` per chunk of
``CHUNK_PIXELS`` pixels, so a render is a deterministic function of its seed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping

import numpy as np

from sgdstat.config import DEFAULTS
from sgdstat.geometry import half_diff_above
from sgdstat.render.analytic import rgb_geometry
from sgdstat.render.lighting import PointLight, SkyEnvironment, tangent_frame
from sgdstat.render.material import Material

__all__ = [
    "CHUNK_PIXELS",
    "SphereView",
    "render_sphere",
    "render_spheres",
]

CHUNK_PIXELS = 2048
"""Pixels shaded per vectorised batch (and per random-number stream)."""


@dataclass(frozen=True)
class SphereView:
    """Pixel geometry of the orthographic unit-sphere image.

    Parameters
    ----------
    resolution : int, optional
        Image side ``N`` in pixels (default the schema's ``render.size``, 256).

    Attributes
    ----------
    mask : ndarray of bool, shape (N, N)
        Pixels that see the sphere.
    normals : ndarray, shape (P, 3)
        World normals of the ``P`` sphere pixels, in row-major pixel order.
    tangents, bitangents : ndarray, shape (P, 3)
        Local-frame axes of those pixels (``x`` and ``y`` of the local frame).
    view_local : ndarray, shape (P, 3)
        The view direction ``(0, 0, 1)`` in each pixel's local frame.
    """

    resolution: int = DEFAULTS["render"]["size"]

    def __post_init__(self):
        n_px = int(self.resolution)
        if n_px < 1:
            raise ValueError(f"resolution must be positive, got {self.resolution!r}")
        c = (np.arange(n_px) + 0.5) * (2.0 / n_px) - 1.0
        x, y = np.meshgrid(c, -c)
        r2 = x * x + y * y
        mask = r2 < 1.0
        normals = np.stack([x[mask], y[mask], np.sqrt(1.0 - r2[mask])], axis=-1)
        t, b = tangent_frame(normals)
        view = np.array([0.0, 0.0, 1.0])
        set_ = object.__setattr__
        set_(self, "mask", mask)
        set_(self, "normals", normals)
        set_(self, "tangents", t)
        set_(self, "bitangents", b)
        set_(self, "view_local", np.stack([t @ view, b @ view, normals @ view], axis=-1))

    def to_local(self, w, sel=slice(None)):
        """World directions ``w`` (shape (p, ..., 3)) into the local frames of pixels ``sel``."""
        t, b, n = (
            a[sel].reshape(a[sel].shape[:1] + (1,) * (w.ndim - 2) + (3,))
            for a in (self.tangents, self.bitangents, self.normals)
        )
        return np.stack([np.sum(w * t, -1), np.sum(w * b, -1), np.sum(w * n, -1)], axis=-1)

    def to_world(self, w, sel=slice(None)):
        """Local directions ``w`` (shape (p, ..., 3)) of pixels ``sel`` into the world frame."""
        t, b, n = (
            a[sel].reshape(a[sel].shape[:1] + (1,) * (w.ndim - 2) + (3,))
            for a in (self.tangents, self.bitangents, self.normals)
        )
        return w[..., 0:1] * t + w[..., 1:2] * b + w[..., 2:3] * n

    def image(self, values):
        """Scatter per-pixel values (shape (P, 3)) into an image (shape (N, N, 3)), 0 elsewhere."""
        out = np.zeros(self.mask.shape + (3,))
        out[self.mask] = values
        return out


def _evaluate_all(brdfs, wi, wo):
    """``{label: f(wi, wo)}``; BRDFs with ``at_angles`` share one
    :func:`~sgdstat.geometry.half_diff_above` of the direction pairs, and those with
    ``at_geometry`` also one :func:`~sgdstat.render.analytic.rgb_geometry` of its angles."""
    angles = geometry = None
    out = {}
    for label, f in brdfs.items():
        if not hasattr(f, "at_angles"):
            out[label] = f(wi, wo)
            continue
        if angles is None:
            angles = half_diff_above(wi, wo)
        if not hasattr(f, "at_geometry"):
            out[label] = f.at_angles(*angles)
            continue
        if geometry is None:
            geometry = rgb_geometry(*angles[1:])
        out[label] = f.at_geometry(angles[0], geometry)
    return out


def _shade_point(brdfs, light, view, sel):
    wl = view.to_local(np.broadcast_to(light.unit_direction, (len(view.normals[sel]), 3)), sel)
    wo = view.view_local[sel]
    e_cos = light.irradiance_rgb * np.maximum(wl[..., 2], 0.0)[..., None]
    return {k: f * e_cos for k, f in _evaluate_all(brdfs, wl, wo).items()}


def _shade_sky(brdfs, proposal, env, view, sel, spp, sun_spp, rng):
    wo = view.view_local[sel][:, None, :]
    n_pix = wo.shape[0]
    u = rng.random((n_pix, spp, 3))
    u_sun = rng.random((n_pix, sun_spp, 2))
    # proposal samples: sky by plain importance sampling, sun by the power heuristic
    wi_b = proposal.sample(wo, u)
    p_b = proposal.pdf(wi_b, wo)
    ww_b = view.to_world(wi_b, sel)
    cos_b = np.maximum(wi_b[..., 2], 0.0)
    ok_b = (cos_b > 0) & (p_b > 0)
    sky_w = (np.where(ok_b, cos_b, 0.0) / np.where(ok_b, p_b, 1.0))[..., None] * env.sky_radiance(
        ww_b
    )
    in_sun = env.in_sun(ww_b) & ok_b
    if np.any(in_sun):
        nb = spp * p_b[in_sun]
        sun_w = (cos_b[in_sun] * nb / (nb * nb + (sun_spp * env.sun_pdf(ww_b[in_sun])) ** 2))
        sun_w = sun_w[:, None] * env.sun_radiance
    # sun-disc samples, only for pixels whose tangent plane the disc reaches
    vis = view.normals[sel] @ env.sun_unit_direction > -np.sin(env.sun_radius)
    disc = sun_spp > 0 and np.any(vis)
    if disc:
        idx = np.flatnonzero(vis)
        ww_s, p_s = env.sample_sun(u_sun[idx, :, 0], u_sun[idx, :, 1])
        wi_s = view.to_local(ww_s, np.arange(sel.start, sel.stop)[idx])
        wo_s = wo[idx]
        cos_s = np.maximum(wi_s[..., 2], 0.0)
        ok_s = cos_s > 0
        p_bs = np.where(ok_s, proposal.pdf(np.where(ok_s[..., None], wi_s, wo_s), wo_s), 0.0)
        ns = sun_spp * p_s
        disc_w = (cos_s * ns / ((spp * p_bs) ** 2 + ns * ns))[..., None]
        f_disc = _evaluate_all(brdfs, wi_s, wo_s)
    out = {}
    for label, f in _evaluate_all(brdfs, wi_b, wo).items():
        shaded = (f * sky_w).mean(axis=1)
        if np.any(in_sun):
            hits = np.zeros(f.shape)
            hits[in_sun] = f[in_sun] * sun_w
            shaded += hits.sum(axis=1)
        if disc:
            shaded[idx] += np.sum(f_disc[label] * disc_w, axis=1) * env.sun_radiance
        out[label] = shaded
    return out


def render_spheres(
    brdfs: Mapping[str, Callable],
    proposal,
    lighting,
    *,
    resolution: int = DEFAULTS["render"]["size"],
    spp: int = DEFAULTS["render"]["spp"],
    sun_spp=None,
    seed: int = DEFAULTS["render"]["seed"],
):
    """Render several BRDFs on the unit sphere with the same sampled directions.

    Every BRDF is estimated from the same proposal samples and sun-disc samples (the
    direction sampling, densities, sky radiance and MIS weights are computed once), so the
    renders' Monte Carlo errors are strongly correlated and their differences carry
    little noise; each render alone is unbiased, as with :func:`render_sphere`.

    Parameters
    ----------
    brdfs : mapping of str to callable
        Label to ``evaluate(wi, wo)`` (see :class:`~sgdstat.render.material.Material`).
        Objects that also have ``at_angles(above, theta_h, theta_d, phi_d)``
        (:class:`~sgdstat.render.analytic.AnalyticBRDF`,
        :class:`~sgdstat.render.merl_lookup.MerlTable`) share one computation of the
        Rusinkiewicz angles; those with ``at_geometry``
        (:class:`~sgdstat.render.analytic.AnalyticBRDF`) also one
        :func:`~sgdstat.render.analytic.rgb_geometry` of them.
    proposal : object
        Importance-sampling proposal (``sample``, ``pdf``; e.g.
        :class:`~sgdstat.render.proposal.SeedProposal`).
    lighting, resolution, spp, sun_spp, seed
        As in :func:`render_sphere`.

    Returns
    -------
    images : dict of str to ndarray, shape (resolution, resolution, 3)
        Linear RGB radiance per label, 0 off the sphere.
    mask : ndarray of bool, shape (resolution, resolution)

    Raises
    ------
    TypeError
        For an unknown lighting type.
    ValueError
        If ``brdfs`` is empty, ``spp < 1`` or ``sun_spp < 0``.
    """
    if not brdfs:
        raise ValueError("need at least one BRDF to render")
    if spp < 1:
        raise ValueError(f"spp must be at least 1, got {spp!r}")
    sun_spp = max(1, spp // 8) if sun_spp is None else int(sun_spp)
    if sun_spp < 0:
        raise ValueError(f"sun_spp must be non-negative, got {sun_spp!r}")
    if not isinstance(lighting, PointLight | SkyEnvironment):
        raise TypeError(f"unknown lighting {type(lighting).__name__}")
    view = SphereView(resolution)
    n_pix = len(view.normals)
    out = {label: np.empty((n_pix, 3)) for label in brdfs}
    for chunk, start in enumerate(range(0, n_pix, CHUNK_PIXELS)):
        sel = slice(start, min(start + CHUNK_PIXELS, n_pix))
        if isinstance(lighting, PointLight):
            shaded = _shade_point(brdfs, lighting, view, sel)
        else:
            rng = np.random.default_rng([seed, chunk])
            shaded = _shade_sky(brdfs, proposal, lighting, view, sel, spp, sun_spp, rng)
        for label, values in shaded.items():
            out[label][sel] = values
    return {label: view.image(v) for label, v in out.items()}, view.mask


def render_sphere(
    material: Material,
    lighting,
    *,
    resolution: int = DEFAULTS["render"]["size"],
    spp: int = DEFAULTS["render"]["spp"],
    sun_spp=None,
    seed: int = DEFAULTS["render"]["seed"],
):
    """Render the unit sphere of a material under a lighting.

    Parameters
    ----------
    material : Material
        BRDF and proposal (see :class:`~sgdstat.render.material.Material`).
    lighting : SkyEnvironment or PointLight
        The lighting (see :mod:`sgdstat.render.lighting`).
    resolution : int, optional
        Image side in pixels (default the schema's ``render.size``, 256).
    spp : int, optional
        BRDF-proposal samples per pixel (sky only; default ``render.spp``, 64).
    sun_spp : int, optional
        Sun-disc samples per pixel (sky only; default ``max(1, spp // 8)``). Pixels whose
        tangent plane the disc does not reach get none.
    seed : int, optional
        Seed of the random streams (sky only; the point light is deterministic; default
        ``render.seed``).

    Returns
    -------
    image : ndarray, shape (resolution, resolution, 3)
        Linear RGB radiance, 0 off the sphere.
    mask : ndarray of bool, shape (resolution, resolution)
        Pixels on the sphere.

    Raises
    ------
    TypeError
        For an unknown lighting type.
    ValueError
        If ``spp < 1`` or ``sun_spp < 0``.
    """
    images, mask = render_spheres(
        {"": material.evaluate}, material.proposal, lighting, resolution=resolution, spp=spp,
        sun_spp=sun_spp, seed=seed,
    )
    return images[""], mask
