"""Cook-Torrance BRDF with a pluggable microfacet distribution.

Bagher et al. (2012), supplemental, "The reflectance function"::

    rho(i, o) = rho_d / pi + rho_s / pi * F(theta_d) D(theta_h) G(i, o) / (cos theta_i cos theta_o)
    G(i, o)   = G1(theta_i) G1(theta_o)

with the seed Fresnel term :func:`~sgdstat.models.fresnel.fresnel` and ``D``, ``G1`` of
a :class:`~sgdstat.models.distributions.Distribution`. Angles are the Rusinkiewicz
``(theta_h, theta_d, phi_d)`` of :mod:`sgdstat.geometry`, radians; ``rho`` is in 1/sr.

Horizon masking: where ``cos theta_i <= 0`` or ``cos theta_o <= 0`` both :func:`brdf`
and :func:`specular` return exactly 0 (the configuration is not a reflection); no
division by the vanishing cosines happens there, so values and gradients stay finite.

Shapes: with ``xp=NUMPY``, angles (numeric data) and parameters broadcast like NumPy,
e.g. parameters of shape ``(nwalkers, 1)`` against angles of shape ``(n,)`` give
``(nwalkers, n)``. With ``xp=CASADI``, numeric angle arrays of shape ``(n,)`` become
``(n, 1)`` constant columns, so scalar symbolic parameters give an ``(n, 1)``
expression; angles may also be CasADi symbols.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from sgdstat.backend import CASADI, NUMPY
from sgdstat.geometry import cos_theta_io, half_diff_from_dirs
from sgdstat.models.distributions import get_distribution
from sgdstat.models.fresnel import fresnel

__all__ = ["Geometry", "brdf", "brdf_at", "brdf_dirs", "specular", "diffuse", "visible"]


def _is_symbolic(*values):
    import casadi as ca

    return any(isinstance(v, (ca.SX, ca.MX)) for v in values)


class Geometry:
    """Per-sample data of one set of angles: horizon mask and the guarded cosines.

    Build it once for angles that are evaluated many times (a likelihood's samples) and
    pass it to :func:`brdf_at`.

    Numeric angles are reduced with NumPy once (for ``xp=CASADI`` they are then turned
    into ``(n, 1)`` constant columns); symbolic angles are handled with ``xp``.
    """

    def __init__(self, theta_h, theta_d, phi_d, xp):
        if _is_symbolic(theta_h, theta_d, phi_d):
            cos_i, cos_o = cos_theta_io(theta_h, theta_d, phi_d, xp=xp)
            self.vis = xp.minimum(cos_i, cos_o) > 0
            ci = xp.where(self.vis, xp.minimum(cos_i, 1.0), 1.0)
            co = xp.where(self.vis, xp.minimum(cos_o, 1.0), 1.0)
            self.theta_h, self.cos_d = theta_h, xp.cos(theta_d)
            self.theta_i, self.theta_o = xp.arccos(ci), xp.arccos(co)
            self.inv_cc = 1.0 / (ci * co)
            return
        th, td, pd = (np.asarray(a, float) for a in (theta_h, theta_d, phi_d))
        if xp is CASADI:
            th, td, pd = (a.reshape(-1) for a in np.broadcast_arrays(th, td, pd))
        cos_i, cos_o = cos_theta_io(th, td, pd)
        vis = np.minimum(cos_i, cos_o) > 0
        # rounding can give cosines a few ulp above 1 (e.g. theta_i = 0): clip before arccos
        ci = np.where(vis, np.minimum(cos_i, 1.0), 1.0)
        co = np.where(vis, np.minimum(cos_o, 1.0), 1.0)
        cols = (th, np.cos(td), np.arccos(ci), np.arccos(co), 1.0 / (ci * co), vis)
        if xp is CASADI:
            import casadi as ca

            cols = tuple(ca.DM(np.asarray(c, float)) for c in cols)
        self.theta_h, self.cos_d, self.theta_i, self.theta_o, self.inv_cc, self.vis = cols


def visible(theta_h, theta_d, phi_d, *, xp=NUMPY):
    """Mask of configurations with ``cos theta_i > 0`` and ``cos theta_o > 0``.

    Parameters
    ----------
    theta_h, theta_d, phi_d : array_like
        Rusinkiewicz angles, radians, broadcastable.
    xp : Namespace, optional

    Returns
    -------
    mask : array_like of bool (NumPy) or 0/1 expression (CasADi)
    """
    return Geometry(theta_h, theta_d, phi_d, xp).vis


def _specular(dist, params, geo, xp):
    F = fresnel(geo.cos_d, params["F0"], params["F1"], xp=xp)
    D = dist.D(geo.theta_h, params, xp=xp)
    if xp is CASADI and not _is_symbolic(geo.theta_i):
        # one G1 call for both columns: table-based G1 builds its parameter part once
        import casadi as ca

        n = geo.theta_i.shape[0]
        g2 = dist.G1(ca.vertcat(geo.theta_i, geo.theta_o), params, xp=xp)
        g = g2[:n] * g2[n:]
    else:
        g = dist.G1(geo.theta_i, params, xp=xp) * dist.G1(geo.theta_o, params, xp=xp)
    return xp.where(geo.vis, params["rho_s"] / xp.pi * F * D * g * geo.inv_cc, 0.0)


def specular(model, params: Mapping[str, Any], theta_h, theta_d, phi_d, *, xp=NUMPY):
    """Specular lobe ``rho_s/pi F D G1(theta_i) G1(theta_o) / (cos_i cos_o)``, 1/sr.

    Parameters
    ----------
    model : str or Distribution
        ``"sgd"``, ``"beckmann"``, ``"ggx"`` or a
        :class:`~sgdstat.models.distributions.Distribution`.
    params : mapping
        ``rho_s, F0, F1`` and the lobe parameters (``rho_d`` is not used).
    theta_h, theta_d, phi_d : array_like or symbols
        Rusinkiewicz angles, radians (see the module docstring for shapes).
    xp : Namespace, optional

    Returns
    -------
    array_like
        0 where ``cos theta_i <= 0`` or ``cos theta_o <= 0``.
    """
    return _specular(get_distribution(model), params, Geometry(theta_h, theta_d, phi_d, xp), xp)


def diffuse(params: Mapping[str, Any], theta_h, theta_d, phi_d, *, xp=NUMPY):
    """Diffuse term ``rho_d / pi`` (1/sr), 0 where a cosine is not positive.

    Parameters
    ----------
    params : mapping
        Needs ``rho_d``.
    theta_h, theta_d, phi_d : array_like or symbols
        Rusinkiewicz angles, radians.
    xp : Namespace, optional
    """
    vis = visible(theta_h, theta_d, phi_d, xp=xp)
    return xp.where(vis, params["rho_d"] / xp.pi, 0.0)


def brdf(model, params: Mapping[str, Any], theta_h, theta_d, phi_d, *, xp=NUMPY):
    """Cook-Torrance BRDF ``rho = rho_d/pi + specular`` in 1/sr.

    Parameters
    ----------
    model : str or Distribution
        ``"sgd"``, ``"beckmann"``, ``"ggx"`` or a Distribution.
    params : mapping
        All of ``model``'s ``param_names``: floats, arrays (broadcast against the
        angles) or CasADi symbols.
    theta_h, theta_d, phi_d : array_like or symbols
        Rusinkiewicz angles, radians (numeric data or CasADi symbols).
    xp : Namespace, optional
        ``NUMPY`` or ``CASADI``.

    Returns
    -------
    rho : array_like
        NumPy: broadcast shape of parameters and angles. CasADi with ``(n,)`` numeric
        angles: an ``(n, 1)`` expression. Exactly 0 where ``cos theta_i <= 0`` or
        ``cos theta_o <= 0``.

    Examples
    --------
    >>> p = dict(rho_d=0.1, rho_s=0.5, m=0.2, F0=0.05, F1=0.0)
    >>> float(brdf("beckmann", p, 0.0, 0.3, 0.0)) > 0.1 / np.pi
    True
    """
    return brdf_at(model, params, Geometry(theta_h, theta_d, phi_d, xp), xp=xp)


def brdf_at(model, params: Mapping[str, Any], geometry: Geometry, *, xp=NUMPY):
    """:func:`brdf` on a precomputed :class:`Geometry` (built with the same ``xp``)."""
    spec = _specular(get_distribution(model), params, geometry, xp)
    return xp.where(geometry.vis, params["rho_d"] / xp.pi, 0.0) + spec


def brdf_dirs(model, params: Mapping[str, Any], wi, wo, *, xp=NUMPY):
    """Cook-Torrance BRDF for direction pairs.

    Parameters
    ----------
    model : str or Distribution
    params : mapping
        As in :func:`brdf`.
    wi, wo : array_like, shape ``(..., 3)``
        Unit incoming/outgoing directions in the local frame (numeric data).
    xp : Namespace, optional

    Returns
    -------
    rho : array_like
        As :func:`brdf` for the angles ``half_diff_from_dirs(wi, wo)`` (shape ``(...)``
        for NumPy).
    """
    theta_h, theta_d, phi_d, _ = half_diff_from_dirs(wi, wo)
    return brdf(model, params, theta_h, theta_d, phi_d, xp=xp)
