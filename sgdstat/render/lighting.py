"""Lighting of the sphere renders: a procedural sky with a sun disc, and a distant point light.

World frame
-----------
Right-handed, ``x`` to the right of the image, ``y`` up, ``z`` towards the (orthographic)
camera. Directions are unit 3-vectors with the last axis of size 3 and point *away* from
the surface (towards the light). Radiance is in arbitrary linear units per channel
(R, G, B with sRGB primaries); irradiance is radiance times steradians.

Sky environment (:class:`SkyEnvironment`)
-----------------------------------------
* Sky gradient, linear in the sine of the elevation ``u = w . up`` over the whole sphere
  of directions::

      L_sky(w) = c0 + c1 u,   c0 = (zenith + ground) / 2,   c1 = (zenith - ground) / 2

  so the zenith (``u = 1``) has radiance ``zenith``, the horizon ``(zenith + ground)/2``
  and the nadir ``ground``. Defaults: zenith ``(0.40, 0.60, 1.00)`` (blue sky), ground
  ``(0.12, 0.10, 0.08)`` (dark brown).
* Sun: a disc of uniform radiance ``L_sun`` and angular radius ``delta`` added to the sky
  in the cone ``w . s >= cos(delta)``. Defaults: direction ``s`` proportional to
  ``(-0.5, 0.6, 0.6)`` (upper left, in front), ``delta = 3 deg`` (six times the real sun,
  so that glossy highlights stay resolvable at 64 samples per pixel), and irradiance at
  normal incidence ``E_sun = L_sun pi sin^2(delta) = (3.0, 2.85, 2.6)`` (warm white).

Irradiance of a surface with normal ``n`` (derived for :meth:`SkyEnvironment.irradiance`,
used by the tests as the independent route):

* sky: ``E_sky(n) = int_{w.n>0} (c0 + c1 w.up)(w.n) dw = pi c0 + (2 pi / 3) c1 (n . up)``,
  because ``int_{w.n>0} w (w.n) dw = n int cos^2 = (2 pi / 3) n``;
* sun: ``E_sun(n) = L_sun pi sin^2(delta) (n . s)`` when the whole disc is above the
  tangent plane (``n . s >= sin(delta)``), because ``int_cap w dw = pi sin^2(delta) s``;
  0 when it is entirely below (``n . s <= -sin(delta)``); no closed form in between.

A Lambertian surface then reflects ``L_o = rho_d E(n) / pi``.

Point light (:class:`PointLight`)
---------------------------------
A distant point light (direction ``l``, irradiance ``E`` at normal incidence per
channel): ``L_o = f(l, v) E max(n . l, 0)``, evaluated without Monte Carlo. Default
direction proportional to ``(-0.5, 0.6, 0.6)`` like the sun, ``E = (3, 3, 3)``, plus no
ambient term.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["SkyEnvironment", "PointLight", "normalize", "tangent_frame", "make_lighting"]

_DEFAULT_LIGHT_DIR = (-0.5, 0.6, 0.6)


def normalize(v):
    """Unit vectors along ``v``.

    Parameters
    ----------
    v : array_like, shape (..., 3)

    Returns
    -------
    u : ndarray, shape (..., 3)
    """
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _rgb(x, name):
    a = np.asarray(x, dtype=float)
    if a.shape != (3,) or np.any(a < 0) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be 3 finite non-negative values, got {x!r}")
    return a


def tangent_frame(n):
    """Orthonormal tangents of unit vectors (Duff et al. 2017, JCGT 6(1), branchless ONB).

    Parameters
    ----------
    n : ndarray, shape (..., 3)
        Unit vectors.

    Returns
    -------
    t, b : ndarray, shape (..., 3)
        Unit vectors with ``(t, b, n)`` a right-handed orthonormal frame.
    """
    x, y, z = n[..., 0], n[..., 1], n[..., 2]
    sign = np.where(z >= 0, 1.0, -1.0)
    a = -1.0 / (sign + z)
    b = x * y * a
    t = np.stack([1.0 + sign * x * x * a, sign * b, -sign * x], axis=-1)
    bt = np.stack([b, sign + y * y * a, -y], axis=-1)
    return t, bt


@dataclass(frozen=True)
class SkyEnvironment:
    """Procedural sky: linear gradient in elevation plus a uniform sun disc.

    Parameters
    ----------
    zenith : array_like, shape (3,), optional
        Sky radiance straight up (RGB, linear).
    ground : array_like, shape (3,), optional
        Radiance straight down (RGB); the gradient is linear in ``w . up`` in between.
    sun_direction : array_like, shape (3,), optional
        Direction towards the sun centre (normalised on construction).
    sun_radius : float, optional
        Angular radius ``delta`` of the sun disc in radians (``0 < delta < pi/2``).
    sun_irradiance : array_like, shape (3,), optional
        Irradiance of the sun at normal incidence, ``L_sun pi sin^2(delta)`` (RGB).
    up : array_like, shape (3,), optional
        The sky's up direction (normalised).

    Notes
    -----
    See the module docstring for the formulas and the analytic irradiance.
    """

    zenith: tuple = (0.40, 0.60, 1.00)
    ground: tuple = (0.12, 0.10, 0.08)
    sun_direction: tuple = _DEFAULT_LIGHT_DIR
    sun_radius: float = float(np.deg2rad(3.0))
    sun_irradiance: tuple = (3.0, 2.85, 2.6)
    up: tuple = (0.0, 1.0, 0.0)
    _c0: np.ndarray = field(init=False, repr=False, compare=False)
    _c1: np.ndarray = field(init=False, repr=False, compare=False)
    _s: np.ndarray = field(init=False, repr=False, compare=False)
    _u: np.ndarray = field(init=False, repr=False, compare=False)
    _lsun: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        z = _rgb(self.zenith, "zenith")
        g = _rgb(self.ground, "ground")
        e = _rgb(self.sun_irradiance, "sun_irradiance")
        if not 0.0 < self.sun_radius < np.pi / 2:
            raise ValueError(f"sun_radius must be in (0, pi/2), got {self.sun_radius!r}")
        set_ = object.__setattr__
        set_(self, "_c0", 0.5 * (z + g))
        set_(self, "_c1", 0.5 * (z - g))
        set_(self, "_s", normalize(self.sun_direction))
        set_(self, "_u", normalize(self.up))
        set_(self, "_lsun", e / (np.pi * np.sin(self.sun_radius) ** 2))

    @property
    def sun_radiance(self):
        """Radiance ``L_sun`` of the sun disc, shape (3,)."""
        return self._lsun.copy()

    @property
    def sun_unit_direction(self):
        """Unit direction ``s`` towards the sun centre, shape (3,)."""
        return self._s.copy()

    @property
    def sun_solid_angle(self):
        """Solid angle of the sun disc, ``2 pi (1 - cos delta)`` in sr."""
        return 4.0 * np.pi * np.sin(0.5 * self.sun_radius) ** 2

    def sky_radiance(self, w):
        """Radiance of the gradient (without the sun) towards ``w``.

        Parameters
        ----------
        w : array_like, shape (..., 3)
            Unit world directions.

        Returns
        -------
        L : ndarray, shape (..., 3)
        """
        u = np.asarray(w, dtype=float) @ self._u
        return self._c0 + self._c1 * u[..., None]

    def in_sun(self, w):
        """Whether directions ``w`` (shape (..., 3)) fall inside the sun disc, shape (...)."""
        return np.asarray(w, dtype=float) @ self._s >= np.cos(self.sun_radius)

    def sun_part(self, w):
        """Radiance of the sun disc alone towards ``w``: ``L_sun`` inside, else 0, (..., 3)."""
        return np.where(self.in_sun(w)[..., None], self._lsun, 0.0)

    def radiance(self, w):
        """Total radiance (sky plus sun) towards ``w``, shape (..., 3)."""
        return self.sky_radiance(w) + self.sun_part(w)

    def sample_sun(self, u1, u2):
        """Directions uniformly distributed over the sun disc.

        Parameters
        ----------
        u1, u2 : array_like, shape (...)
            Independent uniforms in ``[0, 1)``.

        Returns
        -------
        w : ndarray, shape (..., 3)
            Unit world directions inside the disc.
        pdf : float
            Solid-angle density ``1 / sun_solid_angle`` (constant), in 1/sr.
        """
        u1 = np.asarray(u1, dtype=float)
        one_minus_cos = 2.0 * np.sin(0.5 * self.sun_radius) ** 2
        cos_t = 1.0 - u1 * one_minus_cos
        sin_t = np.sqrt(np.maximum(0.0, (u1 * one_minus_cos) * (1.0 + cos_t)))
        phi = 2.0 * np.pi * np.asarray(u2, dtype=float)
        t, b = tangent_frame(self._s)
        w = (
            (sin_t * np.cos(phi))[..., None] * t
            + (sin_t * np.sin(phi))[..., None] * b
            + cos_t[..., None] * self._s
        )
        return normalize(w), 1.0 / self.sun_solid_angle

    def sun_pdf(self, w):
        """Density of :meth:`sample_sun` at ``w`` (1/sr), shape (...)."""
        return np.where(self.in_sun(w), 1.0 / self.sun_solid_angle, 0.0)

    def irradiance(self, n):
        """Analytic irradiance on surfaces with unit normals ``n``.

        Parameters
        ----------
        n : array_like, shape (..., 3)
            Unit world normals.

        Returns
        -------
        E : ndarray, shape (..., 3)
            ``pi c0 + (2 pi/3) c1 (n.up)`` plus the sun term, NaN where the sun disc
            straddles the tangent plane (``|n . s| < sin(delta)``), where it has no
            closed form.
        """
        n = np.asarray(n, dtype=float)
        cos_s = n @ self._s
        e_sky = np.pi * self._c0 + (2.0 * np.pi / 3.0) * self._c1 * (n @ self._u)[..., None]
        e_sun = (
            np.pi * np.sin(self.sun_radius) ** 2 * self._lsun * np.maximum(cos_s, 0.0)[..., None]
        )
        straddle = np.abs(cos_s) < np.sin(self.sun_radius)
        return np.where(straddle[..., None], np.nan, e_sky + e_sun)


@dataclass(frozen=True)
class PointLight:
    """Distant point light, rendered deterministically.

    Parameters
    ----------
    direction : array_like, shape (3,), optional
        Direction towards the light (normalised on construction).
    irradiance : array_like, shape (3,), optional
        Irradiance at normal incidence (RGB).
    """

    direction: tuple = _DEFAULT_LIGHT_DIR
    irradiance: tuple = (3.0, 3.0, 3.0)
    _l: np.ndarray = field(init=False, repr=False, compare=False)
    _e: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "_l", normalize(self.direction))
        object.__setattr__(self, "_e", _rgb(self.irradiance, "irradiance"))

    @property
    def unit_direction(self):
        """Unit direction towards the light, shape (3,)."""
        return self._l.copy()

    @property
    def irradiance_rgb(self):
        """Irradiance at normal incidence, shape (3,)."""
        return self._e.copy()


def make_lighting(name):
    """The documented default lighting by name.

    Parameters
    ----------
    name : {"sky", "point"}

    Returns
    -------
    lighting : SkyEnvironment or PointLight

    Raises
    ------
    ValueError
        For another name.
    """
    if name == "sky":
        return SkyEnvironment()
    if name == "point":
        return PointLight()
    raise ValueError(f"lighting must be 'sky' or 'point', got {name!r}")
