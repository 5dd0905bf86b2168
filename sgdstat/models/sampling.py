"""Importance sampling of Cook-Torrance BRDFs (Bagher et al. 2012, supplemental, sec. 2).

Given a fixed direction ``v`` (the viewing direction ``o`` of the paper), directions
``w`` are drawn from a two-component scheme: with probability
``p_spec = rho_s / (rho_d + rho_s)`` the specular proposal, otherwise the diffuse one.

Specular proposal: a microfacet normal ``m`` is drawn from ``D_GGX(m) cos theta_m``
with roughness ``r`` (the seed's recipe; ``r`` is the distribution's
``roughness_name`` parameter: ``alpha`` for SGD and GGX, ``m`` for Beckmann)::

    theta_m = arctan(r sqrt(u2) / sqrt(1 - u2)),  phi_m = 2 pi u1

so ``P(tan^2 theta_m <= x) = x / (r^2 + x)`` and the density of ``m`` per solid angle is
``q_m(m) = D_GGX(m) cos theta_m = r^2 / (pi cos^3 theta_m (r^2 + tan^2 theta_m)^2)``.
The sampled direction is the mirror ``w = 2 (v . m) m - v``; the Jacobian
``dw/dm = 4 (v . m)`` gives ``q_spec(w) = q_m(m) / (4 (v . m))``. (The seed writes
``|v . m|``, which does not give a unit vector when ``v . m < 0``; such samples, and
those with ``w`` below the horizon, carry weight 0, which keeps the estimator
unbiased because the specular lobe vanishes there.)

Diffuse proposal: cosine-weighted hemisphere, ``q_diff(w) = cos theta_w / pi``.

Two weightings of the same samples are available, both exactly ``f cos / pdf``:

* ``weights="mixture"`` (default): the proposal is the mixture
  ``q(w) = p_spec q_m(h) / (4 (v . h)) + (1 - p_spec) cos theta_w / pi`` with
  ``h = (v + w) / |v + w|``, and every sample gets ``f(v, w) cos theta_w / q(w)`` with
  the full BRDF ``f``. This is the balance-heuristic one-sample estimator; its weight
  is bounded where either component's proposal dominates, so its variance is never
  much worse than either component alone.
* ``weights="component"`` (the seed's scheme): only the chosen component is weighted,
  by the inverse of its selection probability::

      w_spec = rho_spec(v, w) cos theta_w 4 (v . m) / (p_spec q_m(m))
      w_diff = rho_d / (1 - p_spec)

  The seed's printed ``w_spec`` has ``cos theta_i cos theta_o`` where the derivation
  gives ``cos theta_o (v . m)``; this module uses the derived weight.

Each weight is an unbiased estimate of the directional albedo
``int f(v, w) cos theta_w dw``, and ``I(v) = mean(w L(w))`` of the reflected radiance
under lighting ``L``.
"""

from __future__ import annotations

from typing import Callable, Mapping, NamedTuple

import numpy as np

from sgdstat.geometry import half_diff_from_dirs
from sgdstat.models.cook_torrance import brdf, specular
from sgdstat.models.distributions import get_distribution
from sgdstat.models.ggx import ggx_D

__all__ = [
    "Estimate",
    "sample_ggx_normals",
    "sample_cosine_hemisphere",
    "sample_directions",
    "directional_albedo",
    "integrated_illumination",
]


class Estimate(NamedTuple):
    """A Monte Carlo estimate: ``value`` and its standard error ``stderr``."""

    value: float
    stderr: float


def _rng(rng):
    return rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)


def sample_ggx_normals(roughness, u1, u2):
    """Microfacet normals distributed as ``D_GGX(m) cos theta_m`` (seed recipe).

    Parameters
    ----------
    roughness : float
        GGX roughness ``r > 0``.
    u1, u2 : ndarray, shape ``(n,)``
        Uniform numbers in [0, 1).

    Returns
    -------
    m : ndarray, shape ``(n, 3)``
        Unit normals in the upper hemisphere.
    pdf : ndarray, shape ``(n,)``
        Density per steradian, ``D_GGX(m) cos theta_m``.
    """
    theta = np.arctan(roughness * np.sqrt(u2) / np.sqrt(1.0 - u2))
    phi = 2.0 * np.pi * u1
    st, ct = np.sin(theta), np.cos(theta)
    m = np.stack([np.cos(phi) * st, np.sin(phi) * st, ct], axis=-1)
    return m, ggx_D(theta, roughness) * ct


def sample_cosine_hemisphere(u1, u2):
    """Directions with density ``cos theta / pi`` (Malley's method).

    Parameters
    ----------
    u1, u2 : ndarray, shape ``(n,)``
        Uniform numbers in [0, 1).

    Returns
    -------
    w : ndarray, shape ``(n, 3)``
    """
    r = np.sqrt(u2)
    phi = 2.0 * np.pi * u1
    return np.stack([r * np.cos(phi), r * np.sin(phi), np.sqrt(1.0 - u2)], axis=-1)


def _view(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def sample_directions(
    model,
    params: Mapping[str, float],
    v,
    n: int,
    rng,
    *,
    proposal: str = "seed",
    weights: str = "mixture",
):
    """Draw directions and their importance weights for a fixed direction ``v``.

    Parameters
    ----------
    model : str or Distribution
        ``"sgd"``, ``"beckmann"``, ``"ggx"`` or a Distribution.
    params : mapping of float
        The model's parameters (scalars).
    v : array_like, shape ``(3,)``
        Fixed direction (upper hemisphere, normalised here).
    n : int
        Number of samples.
    rng : numpy.random.Generator or int
        Random generator or seed.
    proposal : {"seed", "uniform"}, optional
        ``"seed"``: the two-component scheme of the module docstring.
        ``"uniform"``: uniform hemisphere (density ``1/(2 pi)``), a reference for
        variance comparisons.
    weights : {"mixture", "component"}, optional
        Weighting of the seed proposal's samples (module docstring).

    Returns
    -------
    w : ndarray, shape ``(n, 3)``
        Sampled unit directions (some may lie below the horizon, with weight 0).
    weight : ndarray, shape ``(n,)``
        ``f(v, w) cos theta_w / pdf(w)``; its mean estimates the directional albedo.

    Raises
    ------
    ValueError
        For an unknown ``proposal`` or ``weights``, or ``rho_d + rho_s <= 0`` with the
        seed proposal.
    """
    dist = get_distribution(model)
    rng = _rng(rng)
    v = _view(v)
    u1, u2 = rng.random(n), rng.random(n)
    if proposal == "uniform":
        ct = u2
        st = np.sqrt(1.0 - ct * ct)
        phi = 2.0 * np.pi * u1
        w = np.stack([st * np.cos(phi), st * np.sin(phi), ct], axis=-1)
        th, td, pd, _ = half_diff_from_dirs(w, v)
        return w, brdf(dist, params, th, td, pd) * ct * (2.0 * np.pi)
    if proposal != "seed":
        raise ValueError(f"unknown proposal {proposal!r}; valid: 'seed', 'uniform'")
    if weights not in ("mixture", "component"):
        raise ValueError(f"unknown weights {weights!r}; valid: 'mixture', 'component'")
    rho_d, rho_s = float(params["rho_d"]), float(params["rho_s"])
    if rho_d + rho_s <= 0:
        raise ValueError("rho_d + rho_s must be positive for the seed proposal")
    p_spec = rho_s / (rho_d + rho_s)
    rough = float(params[dist.roughness_name])
    is_spec = rng.random(n) < p_spec

    m, q_m = sample_ggx_normals(rough, u1, u2)
    vm = m @ v
    w_spec = 2.0 * vm[:, None] * m - v
    w = np.where(is_spec[:, None], w_spec, sample_cosine_hemisphere(u1, u2))

    if weights == "mixture":
        ok = (w[:, 2] > 0) & ~(is_spec & (vm <= 0))
        wv = np.where(ok[:, None], w, m)
        th, td, pd, _ = half_diff_from_dirs(wv, v)
        h_pdf = ggx_D(th, rough) * np.cos(th)
        pdf = p_spec * h_pdf / (4.0 * np.cos(td)) + (1.0 - p_spec) * wv[:, 2] / np.pi
        f = brdf(dist, params, th, td, pd)
        return w, np.where(ok, f * wv[:, 2] / np.where(ok, pdf, 1.0), 0.0)

    ok = is_spec & (vm > 0) & (w_spec[:, 2] > 0)
    th, td, pd, _ = half_diff_from_dirs(np.where(ok[:, None], w_spec, m), v)
    f_spec = specular(dist, params, th, td, pd)
    safe_q = np.where(ok, q_m * p_spec, 1.0)
    weight_spec = np.where(ok, f_spec * w_spec[:, 2] * 4.0 * vm / safe_q, 0.0)
    weight_diff = rho_d / (1.0 - p_spec) if p_spec < 1 else 0.0
    return w, np.where(is_spec, weight_spec, weight_diff)


def directional_albedo(
    model,
    params: Mapping[str, float],
    theta_o: float,
    n: int,
    rng,
    *,
    proposal="seed",
    weights="mixture",
):
    """Directional albedo ``a(theta_o) = int f(w, o) cos theta_w dw`` by importance sampling.

    Parameters
    ----------
    model : str or Distribution
    params : mapping of float
    theta_o : float
        Polar angle of the fixed direction ``o = (sin theta_o, 0, cos theta_o)``, radians.
    n : int
        Number of samples.
    rng : numpy.random.Generator or int
    proposal : {"seed", "uniform"}, optional
    weights : {"mixture", "component"}, optional
        See :func:`sample_directions`.

    Returns
    -------
    Estimate
        Mean of the weights and its standard error ``std(weights) / sqrt(n)``.
    """
    v = np.array([np.sin(theta_o), 0.0, np.cos(theta_o)])
    _, weight = sample_directions(model, params, v, n, rng, proposal=proposal, weights=weights)
    return Estimate(float(weight.mean()), float(weight.std(ddof=1) / np.sqrt(n)))


def integrated_illumination(
    model,
    params: Mapping[str, float],
    wo,
    lighting: Callable[[np.ndarray], np.ndarray],
    n: int,
    rng,
    *,
    weights="mixture",
):
    """Reflected radiance ``I(o) = (1/N) sum_k w_k L(i_k)`` (seed, last equation).

    Parameters
    ----------
    model : str or Distribution
    params : mapping of float
    wo : array_like, shape ``(3,)``
        Outgoing (viewing) direction, upper hemisphere.
    lighting : callable
        ``L(directions)`` with directions of shape ``(n, 3)`` returning radiance of shape
        ``(n,)``; called only on directions with non-zero weight.
    n : int
        Number of samples.
    rng : numpy.random.Generator or int
    weights : {"mixture", "component"}, optional
        See :func:`sample_directions`.

    Returns
    -------
    Estimate
        Estimate of ``int f(i, o) L(i) cos theta_i di`` and its standard error.
    """
    w, weight = sample_directions(model, params, wo, n, rng, weights=weights)
    nz = weight != 0
    contrib = np.zeros(n)
    contrib[nz] = weight[nz] * np.asarray(lighting(w[nz]), float)
    return Estimate(float(contrib.mean()), float(contrib.std(ddof=1) / np.sqrt(n)))
