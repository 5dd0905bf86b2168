"""Beckmann microfacet distribution with its closed-form Smith shadowing.

With roughness ``m`` (RMS slope) and ``x = tan**2 theta_m``::

    D(theta_m)  = chi_[0, pi/2](theta_m) exp(-x / m**2) / (pi m**2 cos**4 theta_m)
    Lambda(theta) = (exp(-a**2) / (a sqrt(pi)) - erfc(a)) / 2,  a = 1 / (m tan theta)
    G1(theta)   = chi_[0, pi/2)(theta) / (1 + Lambda(theta))

(Walter et al. 2007, eqs. 25-27). ``D cos theta_m`` integrates to 1 over the hemisphere.
Angles in radians; everything broadcasts and takes ``xp``.
"""

from __future__ import annotations

from sgdstat.backend import NUMPY
from sgdstat.models.microfacet import upper_cos2_sin2

__all__ = ["beckmann_D", "beckmann_lambda", "beckmann_G1"]

_SQRT_PI = 1.7724538509055159


def beckmann_D(theta_m, m, xp=NUMPY):
    """Beckmann normal distribution D(theta_m), 1/sr.

    Parameters
    ----------
    theta_m : array_like or symbol
        Polar angle of the microfacet normal, radians. Zero for ``theta_m >= pi/2``
        (below or on the horizon).
    m : float, array_like or symbol
        RMS slope, ``m > 0``.
    xp : Namespace, optional

    Returns
    -------
    D : array_like
        Broadcast shape of the inputs.
    """
    up, c2, s2 = upper_cos2_sin2(theta_m, xp)
    m2 = m * m
    val = xp.exp(-s2 / (c2 * m2)) / (xp.pi * m2 * c2 * c2)
    return xp.where(up, val, 0.0)


def beckmann_lambda(theta, m, xp=NUMPY):
    """Smith Lambda(theta) for Beckmann, closed form (0 at theta = 0).

    Parameters
    ----------
    theta : array_like or symbol
        Polar angle of the direction, radians, in [0, pi/2).
    m : float, array_like or symbol
        RMS slope.
    xp : Namespace, optional

    Returns
    -------
    Lambda : array_like
        Non-negative, broadcast shape of the inputs.
    """
    t = xp.abs(xp.tan(theta))
    pos = t > 0
    a = 1.0 / (m * xp.where(pos, t, 1.0))
    lam = 0.5 * (xp.exp(-a * a) / (a * _SQRT_PI) - (1.0 - xp.erf(a)))
    return xp.where(pos, xp.maximum(lam, 0.0), 0.0)


def beckmann_G1(theta, m, xp=NUMPY):
    """Smith masking G1(theta) = 1 / (1 + Lambda) for Beckmann, 0 at and below the horizon.

    Parameters
    ----------
    theta : array_like or symbol
        Polar angle of the direction, radians.
    m : float, array_like or symbol
        RMS slope.
    xp : Namespace, optional

    Returns
    -------
    G1 : array_like
        In [0, 1], broadcast shape of the inputs.
    """
    vis = xp.cos(theta) > 0
    return xp.where(vis, 1.0 / (1.0 + beckmann_lambda(theta, m, xp=xp)), 0.0)
