"""Pieces shared by the microfacet distributions (SGD, Beckmann, GGX)."""

from __future__ import annotations

from sgdstat.backend import NUMPY

__all__ = ["upper_cos2_sin2"]


def upper_cos2_sin2(theta_m, xp=NUMPY):
    """Horizon mask and guarded squared cosine and sine of a microfacet angle.

    Parameters
    ----------
    theta_m : array_like or symbol
        Polar angle of the microfacet normal, radians.
    xp : Namespace, optional

    Returns
    -------
    up : array_like of bool
        ``cos theta_m > 0`` (the normal is above the horizon).
    cos2, sin2 : array_like
        ``cos**2`` and ``sin**2`` of ``theta_m``; ``cos2`` is 1 where ``up`` is false, so a
        distribution written with them stays finite there and the caller masks it with
        ``xp.where(up, value, 0.0)``.
    """
    c = xp.cos(theta_m)
    up = c > 0
    c = xp.where(up, c, 1.0)
    s = xp.sin(theta_m)
    return up, c * c, s * s
