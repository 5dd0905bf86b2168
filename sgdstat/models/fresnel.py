"""The seed's Fresnel term (Bagher et al. 2012, supplemental, "The Fresnel term is").

``F(theta_d) = F0 + (1 - F0) (1 - cos theta_d)**5 - F1 cos theta_d``: Schlick's form
with an extra linear term. ``F(0) = F0 - F1`` at normal incidence, ``F = 1`` at grazing
incidence. The published fits satisfy ``F0 >= 0``, ``F1 >= -1``, ``F0 - F1 <= 1``.
"""

from __future__ import annotations

from sgdstat.backend import NUMPY

__all__ = ["fresnel"]


def fresnel(cos_d, F0, F1, xp=NUMPY):
    """Seed Fresnel factor.

    Parameters
    ----------
    cos_d : array_like or symbol
        ``cos theta_d = i . h`` (dimensionless), any shape broadcastable with ``F0``,
        ``F1``.
    F0, F1 : float, array_like or symbol
        Fresnel parameters (dimensionless).
    xp : Namespace, optional
        Array namespace; only arithmetic is used, so it is accepted for uniformity.

    Returns
    -------
    F : array_like
        Broadcast shape of the inputs.
    """
    q = 1.0 - cos_d
    q2 = q * q
    return F0 + (1.0 - F0) * (q2 * q2 * q) - F1 * cos_d
