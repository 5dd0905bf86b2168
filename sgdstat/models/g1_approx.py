"""The seed's closed-form approximation of the SGD shadowing/masking term G1.

Bagher, Soler & Holzschuch (EGSR 2012), supplemental material, "the following
approximation can be used"::

    G1(theta) ~ 1                                           if theta <= theta0
              ~ 1 + lambda * (1 - exp(c * (theta - theta0)**k))  otherwise
    theta0    = pi/2 - (ln(1 + 1/lambda) / c)**(1/k)

``theta0`` is not a free parameter: it is the angle that makes the approximation reach
0 exactly at ``theta = pi/2`` (this reproduces the theta0 column of all 300 published
rows). The published ``c`` spans 1e-8 .. 1e110 and ``k`` reaches several hundred, so
both functions work with ``log c`` and never form ``c`` or ``(theta - theta0)**k``
directly: ``c * x**k = exp(log c + k log x)``.

Angles in radians. All functions take ``xp`` (see :mod:`sgdstat.backend`) and broadcast
like NumPy.
"""

from __future__ import annotations

from sgdstat.backend import NUMPY

__all__ = ["g1_theta0", "g1_approx"]


def _log_c(xp, c, log_c):
    if (c is None) == (log_c is None):
        raise ValueError("give exactly one of c and log_c")
    return xp.log(c) if log_c is None else log_c


def g1_theta0(lam, c=None, k=None, xp=NUMPY, *, log_c=None):
    """Onset angle theta0 of the seed's G1 approximation.

    ``theta0 = pi/2 - (ln(1 + 1/lam) / c)**(1/k)``, evaluated as
    ``pi/2 - exp((ln ln(1 + 1/lam) - ln c) / k)``.

    Parameters
    ----------
    lam : float or array_like
        lambda > 0 (dimensionless), any broadcastable shape.
    c : float or array_like, optional
        c > 0 (rad**-k). Give either ``c`` or ``log_c``.
    k : float or array_like
        Exponent k > 0 (dimensionless). Required.
    xp : Namespace, optional
        Array namespace (``NUMPY`` or ``CASADI``).
    log_c : float or array_like, optional
        Natural log of c, as an alternative to ``c`` (keyword only).

    Returns
    -------
    theta0 : array_like
        Onset angle in radians, broadcast shape of the inputs. It may be negative
        (published rows have theta0 down to about -0.07).

    Raises
    ------
    ValueError
        If neither or both of ``c`` and ``log_c`` are given, or ``k`` is missing.
    """
    if k is None:
        raise ValueError("k is required")
    lc = _log_c(xp, c, log_c)
    return xp.pi / 2 - xp.exp((xp.log(xp.log1p(1.0 / lam)) - lc) / k)


def g1_approx(theta, lam, c=None, k=None, xp=NUMPY, *, log_c=None):
    """The seed's G1 approximation, clipped to [0, 1].

    ``G1 = 1`` for ``theta <= theta0`` and
    ``1 + lam * (1 - exp(c * (theta - theta0)**k))`` above, with ``theta0`` from
    :func:`g1_theta0`. The exponent ``u = c (theta - theta0)**k`` is computed as
    ``exp(log c + k log(theta - theta0))`` and capped at ``ln(1 + 1/lam)``, the value
    at which G1 reaches 0 (``theta = pi/2``); beyond it G1 is 0, so nothing overflows
    and gradients stay finite.

    Parameters
    ----------
    theta : float or array_like
        Polar angle from the normal, radians, any shape broadcastable with the others.
    lam, c, k, log_c : float or array_like
        As in :func:`g1_theta0` (give ``c`` or ``log_c``).
    xp : Namespace, optional
        Array namespace (``NUMPY`` or ``CASADI``).

    Returns
    -------
    G1 : array_like
        Values in [0, 1], broadcast shape of the inputs.
    """
    if k is None:
        raise ValueError("k is required")
    lc = _log_c(xp, c, log_c)
    u0 = xp.log1p(1.0 / lam)
    theta0 = xp.pi / 2 - xp.exp((xp.log(u0) - lc) / k)
    x = theta - theta0
    above = x > 0
    log_x = xp.log(xp.where(above, x, 1.0))
    u = xp.minimum(xp.exp(xp.minimum(lc + k * log_x, xp.log(u0))), u0)
    g = 1.0 - lam * xp.expm1(u)
    return xp.where(above, xp.clip(g, 0.0, 1.0), 1.0)
