"""GGX (Trowbridge-Reitz) microfacet distribution with its closed-form Smith shadowing.

With roughness ``alpha`` and ``x = tan**2 theta_m``::

    D(theta_m)    = chi_[0, pi/2](theta_m) alpha**2 / (pi cos**4 theta_m (alpha**2 + x)**2)
    Lambda(theta) = (sqrt(1 + alpha**2 tan**2 theta) - 1) / 2
    G1(theta)     = chi_[0, pi/2)(theta) / (1 + Lambda(theta))

(Walter et al. 2007, eqs. 33-34). ``Lambda`` is evaluated as
``a / (2 (1 + sqrt(1 + a)))`` with ``a = alpha**2 tan**2 theta`` to avoid cancellation.
Angles in radians; everything broadcasts and takes ``xp``.
"""

from __future__ import annotations

from sgdstat.backend import NUMPY
from sgdstat.models.microfacet import upper_cos2_sin2

__all__ = ["ggx_D", "ggx_lambda", "ggx_G1"]


def ggx_D(theta_m, alpha, xp=NUMPY):
    """GGX normal distribution D(theta_m), 1/sr.

    Parameters
    ----------
    theta_m : array_like or symbol
        Polar angle of the microfacet normal, radians. Zero for ``theta_m >= pi/2``.
    alpha : float, array_like or symbol
        Roughness, ``alpha > 0``.
    xp : Namespace, optional

    Returns
    -------
    D : array_like
        Broadcast shape of the inputs.
    """
    up, c2, s2 = upper_cos2_sin2(theta_m, xp)
    a2 = alpha * alpha
    den = a2 * c2 + s2
    val = a2 / (xp.pi * den * den)
    return xp.where(up, val, 0.0)


def ggx_lambda(theta, alpha, xp=NUMPY):
    """Smith Lambda(theta) for GGX, closed form.

    Parameters
    ----------
    theta : array_like or symbol
        Polar angle of the direction, radians, in [0, pi/2).
    alpha : float, array_like or symbol
        Roughness.
    xp : Namespace, optional

    Returns
    -------
    Lambda : array_like
        Non-negative, broadcast shape of the inputs.
    """
    t = xp.tan(theta)
    a = alpha * alpha * (t * t)
    return a / (2.0 * (1.0 + xp.sqrt(1.0 + a)))


def ggx_G1(theta, alpha, xp=NUMPY):
    """Smith masking G1(theta) = 1 / (1 + Lambda) for GGX, 0 at and below the horizon.

    Parameters
    ----------
    theta : array_like or symbol
        Polar angle of the direction, radians.
    alpha : float, array_like or symbol
        Roughness.
    xp : Namespace, optional

    Returns
    -------
    G1 : array_like
        In [0, 1], broadcast shape of the inputs.
    """
    vis = xp.cos(theta) > 0
    return xp.where(vis, 1.0 / (1.0 + ggx_lambda(theta, alpha, xp=xp)), 0.0)
