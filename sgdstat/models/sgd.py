"""Shifted Gamma microfacet Distribution (SGD) of Bagher, Soler & Holzschuch (EGSR 2012).

Supplemental material, "The SGD normal distribution function"::

    D(theta_m) = chi_[0, pi/2)(theta_m) P22(tan**2 theta_m) / (pi cos**4 theta_m)
    P22(x)     = K exp(-(alpha + x/alpha)) / (alpha + x/alpha)**p
    K          = 1 / (alpha Gamma(1 - p, alpha))
    Lambda     = int_{cot theta}^inf (r tan theta - 1) P2(r) dr,   G1 = 1 / (1 + Lambda)
    P2(r)      = U(p, p + 1/2, alpha + r**2/alpha) exp(-alpha - r**2/alpha)
                 / (sqrt(pi alpha) Gamma(1 - p, alpha))

Conventions: ``x = tan**2 theta_m`` is the squared slope of the microfacet normal, so
``P22(x) / pi`` is the density of the 2-D slope vector and ``int_0^inf P22(x) dx = 1``;
``P2`` is the density of one slope component. ``alpha > 0`` (dimensionless; ``p = 0`` is
Beckmann with ``m**2 = alpha``) and ``p >= 0``, including ``p >= 1`` where the order
``1 - p`` of the upper incomplete gamma function is zero or negative. Angles in radians.

CasADi has no incomplete gamma function, so ``Gamma(1 - p, alpha)`` is a fixed 64-node
Gauss-Legendre quadrature on the substitution ``t = alpha cosh(v)**2`` (smooth and
differentiable in ``alpha`` and ``p``, relative error ~1e-14). The exact ``Lambda`` uses
the isotropic identity (polar coordinates in slope space, ``a = cot theta``)::

    int_a^inf (r - a) P2(r) dr = (1/pi) int_{a**2}^inf P22(x) (sqrt(x - a**2)
                                  - a arccos(a / sqrt(x))) dx

with the same kind of substitution ``alpha + x/alpha = t0 cosh(v)**2``,
``t0 = alpha + a**2/alpha``, which makes the integrand analytic in ``v``; a graded first
panel resolves the kernel's branch points near ``v = 0`` at grazing angles (80 nodes).

``sgd_K``, ``sgd_P22`` and ``sgd_D`` take ``xp`` (see :mod:`sgdstat.backend`);
``sgd_P2``, ``sgd_lambda`` and ``sgd_G1`` are NumPy/SciPy only.
"""

from __future__ import annotations

import numpy as np
from scipy import integrate, special

from sgdstat.backend import NUMPY
from sgdstat.models.microfacet import upper_cos2_sin2

__all__ = ["sgd_K", "sgd_P22", "sgd_D", "sgd_P2", "sgd_lambda", "sgd_G1", "sgd_lambda_quad"]


def _gauss_legendre_01(n):
    """Gauss-Legendre nodes and weights on [0, 1]."""
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1.0), 0.5 * w


#: 64 nodes for Gamma(1 - p, alpha) and the U cross-check.
_NODES, _WEIGHTS = _gauss_legendre_01(64)
#: Lambda: 32 nodes on the graded panel [0, v1], 48 on [v1, vmax].
_NODES_NEAR, _WEIGHTS_NEAR = _gauss_legendre_01(32)
_NODES_FAR, _WEIGHTS_FAR = _gauss_legendre_01(48)
#: End v1 of the graded first panel of the Lambda quadrature (in v, t = t0 cosh(v)**2).
_V_SPLIT = 0.5
#: Smallest grading scale delta of that panel (bounds its length in s).
_DELTA_MIN = 1.0e-6
#: Quadratures stop where exp(-(t - t_start)) = exp(-_TAU_MAX) ~ 4e-18.
_TAU_MAX = 40.0
#: Beyond cot(theta)**2 / alpha = _T0_ZERO, Lambda < exp(-_T0_ZERO) underflows to 0.
_T0_ZERO = 1.0e4
#: Below this q, q - arctan(q) is summed from its Taylor series (no cancellation).
_Q_SERIES = 0.1
#: Taylor coefficients of (q - arctan q) / q**3 in powers of q**2.
_ATAN_SERIES = np.array([(-1) ** k / (2 * k + 3) for k in range(8)])
#: Relative disagreement between scipy's hyperu and the fixed quadrature that rejects hyperu.
_HYPERU_RTOL = 1.0e-10
#: Relative tolerance of the adaptive (scipy.integrate.quad) fallbacks.
_QUAD_RTOL = 1.0e-13
#: Points per block in the NumPy Lambda quadrature (keeps blocks in cache).
_BLOCK = 4096


def _upper_gamma_1mp(alpha, p, xp):
    """Upper incomplete gamma Gamma(1 - p, alpha) by fixed quadrature.

    ``Gamma(1 - p, alpha) = int_alpha^inf t**-p exp(-t) dt``; with ``t = alpha cosh(v)**2``,
    ``dt = alpha sinh(2 v) dv`` and ``v`` in ``[0, acosh(sqrt(1 + 40/alpha))]``.
    """
    r = xp.sqrt(_TAU_MAX / alpha)
    vmax = xp.log(r + xp.sqrt(1.0 + r * r))
    log_alpha = xp.log(alpha)

    def integrand(s):
        e = xp.exp(s * vmax)
        cosh2 = 0.25 * (e + 1.0 / e) ** 2
        sinh_2v = 0.5 * (e * e - 1.0 / (e * e))
        return xp.exp(-alpha * cosh2 - p * (log_alpha + xp.log(cosh2))) * sinh_2v

    return xp.node_sum(_NODES, _WEIGHTS, integrand, alpha, p) * alpha * vmax


def sgd_K(alpha, p, xp=NUMPY):
    """SGD normalisation constant K = 1 / (alpha Gamma(1 - p, alpha)).

    Parameters
    ----------
    alpha : float, array_like or symbol
        SGD alpha > 0 (dimensionless); tested on 1e-6 .. 2.
    p : float, array_like or symbol
        SGD p >= 0 (dimensionless), ``p >= 1`` included (order ``1 - p <= 0``).
    xp : Namespace, optional
        ``NUMPY`` (default) or ``CASADI`` (symbolic ``alpha``, ``p``).

    Returns
    -------
    K : array_like or symbol
        Broadcast shape of ``alpha`` and ``p``; makes ``int_0^inf P22(x) dx = 1``.

    Notes
    -----
    Supplemental material of Bagher et al. (2012), definition of ``K_{alpha,p}``.
    ``Gamma(1 - p, alpha)`` is a 64-node Gauss-Legendre quadrature (see the module
    docstring), so the expression is smooth in both parameters and CasADi can
    differentiate it.
    """
    return 1.0 / (alpha * _upper_gamma_1mp(alpha, p, xp))


def sgd_P22(x, alpha, p, xp=NUMPY):
    """SGD squared-slope density P22(x) = K exp(-(alpha + x/alpha)) (alpha + x/alpha)**-p.

    Parameters
    ----------
    x : array_like
        Squared slope ``tan**2 theta_m >= 0`` (dimensionless).
    alpha, p : float, array_like or symbol
        SGD parameters (see :func:`sgd_K`).
    xp : Namespace, optional
        ``NUMPY`` (default) or ``CASADI``.

    Returns
    -------
    P22 : array_like or symbol
        Broadcast shape of the inputs; ``int_0^inf P22(x) dx = 1`` and ``P22(x) / pi`` is
        the density of the 2-D slope vector.

    Notes
    -----
    Supplemental material of Bagher et al. (2012), definition of ``P22``.
    """
    t = alpha + x / alpha
    return sgd_K(alpha, p, xp=xp) * xp.exp(-t - p * xp.log(t))


def sgd_D(theta_m, alpha, p, xp=NUMPY):
    """SGD normal distribution D(theta_m) = chi P22(tan**2 theta_m) / (pi cos**4 theta_m), 1/sr.

    Parameters
    ----------
    theta_m : array_like
        Polar angle of the microfacet normal, radians. ``D = 0`` at and below the horizon
        (``cos theta_m <= 0``), without NaN.
    alpha, p : float, array_like or symbol
        SGD parameters (see :func:`sgd_K`).
    xp : Namespace, optional
        ``NUMPY`` (default) or ``CASADI``.

    Returns
    -------
    D : array_like or symbol
        Broadcast shape of the inputs; ``int D cos theta_m d omega = 1`` over the
        hemisphere.

    Notes
    -----
    Supplemental material of Bagher et al. (2012), "The SGD normal distribution function".
    """
    up, c2, s2 = upper_cos2_sin2(theta_m, xp)
    val = sgd_P22(s2 / c2, alpha, p, xp=xp) / (xp.pi * c2 * c2)
    return xp.where(up, val, 0.0)


def _hyperu_fixed(p, z):
    """U(p, p + 1/2, z) by fixed quadrature of the slope marginalisation (cross-check).

    Kummer's transformation and ``t = w**2``, ``w = sinh(s)`` give
    ``U = (2/sqrt(pi)) z**(1/2 - p) int_0^inf exp(-z sinh(s)**2) cosh(s)**(1 - 2p) ds``,
    integrated with 64 Gauss-Legendre nodes up to ``z sinh(s)**2 = 40``.
    """
    z = z[..., None]
    p = p[..., None]
    r = np.sqrt(_TAU_MAX / z)
    smax = np.log(r + np.sqrt(1.0 + r * r))
    e = np.exp(smax * _NODES)
    ch = 0.5 * (e + 1.0 / e)
    sh = 0.5 * (e - 1.0 / e)
    f = np.exp(-z * sh * sh + (1.0 - 2.0 * p) * np.log(ch))
    integral = (f @ _WEIGHTS)[..., None] * smax
    return (integral * 2.0 / np.sqrt(np.pi) * z ** (0.5 - p))[..., 0]


def _hyperu_quad(p, z):
    """U(p, p + 1/2, z) from the integral representation with ``a = p`` (adaptive quad).

    ``U(a, b, z) = (1/Gamma(a)) int_0^inf exp(-z t) t**(a-1) (1+t)**(b-a-1) dt`` (DLMF 13.4.4),
    ``b - a - 1 = -1/2``, split at ``t = 1``: ``[0, 1]`` with QUADPACK's algebraic weight,
    ``[1, inf)`` in ``u = ln t`` up to ``z t = 200``. For ``p < 1/2`` the term
    ``int exp(-z t) t**(p-1) dt = Gamma(p) z**-p`` is taken out first so that ``p -> 0``
    (``U -> 1``) stays exact. Scalar ``p >= 0``, ``z > 0``.
    """
    if p == 0.0:
        return 1.0
    umax = max(np.log(200.0 / z), 1.0)
    subtract = p < 0.5
    peak = np.log(max(p - (0.0 if subtract else 0.5), 1e-3) / z)
    points = [u for u in (peak - 2.0, peak, peak + 2.0) if 0.0 < u < umax] or None
    opts = dict(epsabs=0.0, epsrel=_QUAD_RTOL, limit=200)
    if subtract:
        head, _ = integrate.quad(
            lambda t: -np.exp(-z * t) / (np.sqrt(1.0 + t) * (1.0 + np.sqrt(1.0 + t))),
            0.0,
            1.0,
            weight="alg",
            wvar=(p, 0.0),
            **opts,
        )
        tail, _ = integrate.quad(
            lambda u: np.exp(p * u - z * np.exp(u)) * (1.0 / np.sqrt(1.0 + np.exp(u)) - 1.0),
            0.0,
            umax,
            points=points,
            **opts,
        )
        return z ** (-p) + special.rgamma(p) * (head + tail)
    head, _ = integrate.quad(
        lambda t: np.exp(-z * t) / np.sqrt(1.0 + t),
        0.0,
        1.0,
        weight="alg",
        wvar=(p - 1.0, 0.0),
        **opts,
    )
    tail, _ = integrate.quad(
        lambda u: np.exp(p * u - z * np.exp(u)) / np.sqrt(1.0 + np.exp(u)),
        0.0,
        umax,
        points=points,
        **opts,
    )
    return special.rgamma(p) * (head + tail)


def _hyperu_guarded(p, z):
    """``scipy.special.hyperu(p, p + 1/2, z)`` with a guard against NaN and inaccuracy.

    scipy's value is kept where it is finite and agrees with :func:`_hyperu_fixed` to
    ``_HYPERU_RTOL``; elsewhere (isolated NaN, ~5e-4 errors near ``p = 0``, ~7e-7 errors
    for ``p`` in (1, 2) at ``z ~ 15``) :func:`_hyperu_quad` replaces it. Arrays of one shape.
    """
    u = special.hyperu(p, p + 0.5, z)
    check = _hyperu_fixed(p, z)
    bad = ~(np.abs(u - check) <= _HYPERU_RTOL * np.abs(check))
    out = np.array(u, dtype=float)
    for i in np.flatnonzero(bad):
        out.flat[i] = _hyperu_quad(float(p.flat[i]), float(z.flat[i]))
    return out


def sgd_P2(r, alpha, p):
    """SGD slope marginal P2(r), density of one slope component (NumPy/SciPy only).

    ``P2(r) = U(p, p + 1/2, z) exp(-z) / (sqrt(pi alpha) Gamma(1 - p, alpha))`` with
    ``z = alpha + r**2 / alpha`` and Tricomi's confluent hypergeometric ``U``.

    Parameters
    ----------
    r : array_like
        Slope component (dimensionless, any sign).
    alpha, p : array_like
        SGD parameters, ``alpha > 0``, ``p >= 0`` (see :func:`sgd_K`).

    Returns
    -------
    P2 : ndarray
        float64, broadcast shape of the inputs, ``int P2 dr = 1``; equals
        ``(1/pi) int P22(r**2 + y**2) dy``.

    Notes
    -----
    Supplemental material of Bagher et al. (2012), definition of ``P2``; the square root
    covers ``pi alpha``. ``U`` comes from ``scipy.special.hyperu``, guarded: values that are
    NaN or disagree with an independent fixed quadrature by more than 1e-10 relative are
    recomputed from the integral representation of ``U`` with ``scipy.integrate.quad``
    (about 1 ms per recomputed point; a few per cent of a typical grid).
    """
    r, alpha, p = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (r, alpha, p)))
    z = alpha + r * r / alpha
    u = _hyperu_guarded(p, z)
    return u * np.exp(-z) / (np.sqrt(np.pi * alpha) * _upper_gamma_1mp(alpha, p, NUMPY))


def _q_minus_arctan_q(q, xp):
    """``q - arctan(q)`` for ``q >= 0`` without cancellation at small ``q``.

    Below ``_Q_SERIES`` the Taylor series ``sum_k (-1)**k q**(2k+3) / (2k+3)`` is summed to
    ``k = 7`` (truncation ~q**14 relative, < 1e-14), by Horner's rule in ``q**2``.
    """
    q2 = q * q
    series = 0.0
    for coefficient in _ATAN_SERIES[::-1]:
        series = series * q2 + float(coefficient)
    return xp.where(q < _Q_SERIES, q * q2 * series, q - xp.arctan(q))


def _lambda_over_tan(a, alpha, p, log_k, xp=NUMPY):
    """Exact Lambda / tan(theta) at ``a = cot theta > 0`` with ``t0 <= _T0_ZERO``.

    ``Lambda / tan = (alpha/pi) K int_{t0}^inf exp(-t) t**-p h dt`` with ``t = t0 cosh(v)**2``,
    ``h = sqrt(eps) - a arctan(sqrt(eps)/a)``, ``eps = (a**2 + alpha**2) sinh(v)**2``. The
    factor ``K exp(-t0) t0**-p`` is taken out in logs so tiny values keep full precision
    (``log_k = ln K``).

    ``h`` has branch points at ``v = +-i delta``, ``delta = arctan(a/alpha)``, close to the
    real axis near the horizon (``a << alpha``). The first panel ``[0, v1]`` therefore uses
    ``v = delta sinh(s)`` (``delta`` clipped to ``[_DELTA_MIN, v1]``), which moves them to
    ``s = +-i pi/2``; the second panel ``[v1, vmax]`` is linear.

    Element-wise in ``a, alpha, p, log_k`` (1-D arrays or CasADi scalars, ``xp``); the
    compiled kernel (:mod:`sgdstat.models.sgd_kernel`) is this function traced.
    """
    t0 = alpha + a * a / alpha
    r = xp.sqrt(_TAU_MAX / t0)
    vmax = xp.log(r + xp.sqrt(1.0 + r * r))
    v1 = xp.minimum(vmax, _V_SPLIT)
    delta = xp.maximum(xp.arctan(a / alpha), _DELTA_MIN)
    delta = xp.where(delta > v1, v1, delta)  # a selection: vectorises where fmin may not
    ratio = v1 / delta
    smax = xp.log(ratio + xp.sqrt(1.0 + ratio * ratio))
    q_per_sinh = xp.sqrt(1.0 + (alpha / a) ** 2)

    def near(s):
        es = xp.exp(smax * s)
        v = 0.5 * delta * (es - 1.0 / es)
        return _lambda_kernel(v, q_per_sinh, t0, p, xp) * (0.5 * delta * (es + 1.0 / es) * smax)

    def far(s):
        return _lambda_kernel(v1 + (vmax - v1) * s, q_per_sinh, t0, p, xp)

    integral = (xp.node_sum(_NODES_NEAR, _WEIGHTS_NEAR, near, a)
                + (vmax - v1) * xp.node_sum(_NODES_FAR, _WEIGHTS_FAR, far, a))
    pref = xp.exp(log_k - t0 + (1.0 - p) * xp.log(t0)) * alpha * a
    return pref * integral / xp.pi


def _lambda_kernel(v, q_per_sinh, t0, p, xp):
    """Integrand of :func:`_lambda_over_tan` in ``v`` divided by ``a``, shape of ``v``."""
    e = xp.exp(v)
    ei = 1.0 / e
    ch = 0.5 * (e + ei)
    sh = 0.5 * (e - ei)
    return (
        xp.exp(-t0 * sh * sh - 2.0 * p * xp.log(ch))
        * _q_minus_arctan_q(q_per_sinh * sh, xp)
        * (2.0 * ch * sh)
    )


def sgd_lambda(theta, alpha, p):
    """Exact Smith Lambda(theta) of the SGD, by fixed quadrature (NumPy arrays).

    Parameters
    ----------
    theta : array_like
        Polar angle of the direction, radians; ``|theta|`` is used. ``Lambda = 0`` at
        ``theta = 0`` and ``inf`` for ``|theta| >= pi/2`` (at or below the horizon).
    alpha, p : array_like
        SGD parameters, ``alpha > 0``, ``p >= 0`` (see :func:`sgd_K`).

    Returns
    -------
    Lambda : ndarray
        float64, broadcast shape of the inputs, ``>= 0``; NaN where ``theta`` is NaN or
        the parameters are invalid (``alpha <= 0``, ``p < 0``, non-finite).

    Notes
    -----
    Supplemental material of Bagher et al. (2012), definition of ``Lambda``, rewritten
    over ``P22`` (module docstring) and integrated with 32 + 48 Gauss-Legendre nodes on an
    alpha-scaled ``cosh`` substitution: relative error of ``Lambda`` ~1e-12 (absolute
    error of ``G1`` ~1e-14). The quadrature runs in the compiled kernel of
    :mod:`sgdstat.models.sgd_kernel` (about 1e6 points per second on one core), or in
    NumPy without a C compiler (a few 1e5 points per second). ``K`` is evaluated
    on the broadcast of ``alpha`` and ``p`` only, so tables over a ``theta`` axis pay for
    it once per parameter pair.
    """
    theta = np.abs(np.asarray(theta, dtype=float))
    alpha_b, p_b = np.broadcast_arrays(np.asarray(alpha, dtype=float), np.asarray(p, dtype=float))
    ok = (alpha_b > 0) & (p_b >= 0) & np.isfinite(alpha_b + p_b)
    alpha_b, p_b = np.where(ok, alpha_b, 1.0), np.where(ok, p_b, 0.0)
    log_k = -np.log(alpha_b * _upper_gamma_1mp(alpha_b, p_b, NUMPY))
    theta, alpha_f, p_f, log_k, ok = np.broadcast_arrays(theta, alpha_b, p_b, log_k, ok)
    shape = theta.shape
    theta, alpha_f, p_f, log_k, ok = (np.ravel(v) for v in (theta, alpha_f, p_f, log_k, ok))
    visible = theta < 0.5 * np.pi
    s = np.sin(theta)
    a = np.cos(theta) / np.where(s > 0, s, 1.0)
    compute = ok & visible & (s > 0) & (a <= np.sqrt(_T0_ZERO * alpha_f))
    out = np.where(ok & ~np.isnan(theta), np.where(visible, 0.0, np.inf), np.nan)
    idx = np.flatnonzero(compute)
    from sgdstat.models.sgd_kernel import compiled_lambda

    kernel = compiled_lambda() if idx.size else None
    if kernel is not None:
        out[idx] = kernel(a[idx], alpha_f[idx], p_f[idx], log_k[idx]) / a[idx]
    for start in range(0, idx.size if kernel is None else 0, _BLOCK):
        sel = idx[start : start + _BLOCK]
        out[sel] = _lambda_over_tan(a[sel], alpha_f[sel], p_f[sel], log_k[sel]) / a[sel]
    return out.reshape(shape)


def sgd_G1(theta, alpha, p):
    """Exact Smith masking G1(theta) = 1 / (1 + Lambda(theta)) of the SGD (NumPy only).

    Parameters
    ----------
    theta : array_like
        Polar angle of the direction, radians. ``G1 = 1`` at ``theta = 0`` and ``0`` for
        ``|theta| >= pi/2``; it tends to 0 continuously at the horizon.
    alpha, p : array_like
        SGD parameters (see :func:`sgd_K`).

    Returns
    -------
    G1 : ndarray
        float64 in [0, 1], broadcast shape of the inputs (NaN where Lambda is NaN).

    Notes
    -----
    Supplemental material of Bagher et al. (2012), definition of ``G1``; ``Lambda`` from
    :func:`sgd_lambda`.
    """
    return 1.0 / (1.0 + sgd_lambda(theta, alpha, p))


def sgd_lambda_quad(theta, alpha, p):
    """Exact Lambda(theta) as the tail integral of P2 (slow reference route, NumPy/SciPy).

    ``Lambda = int_{cot theta}^inf (r tan theta - 1) P2(r) dr`` with
    ``scipy.integrate.quad`` for each point, breakpoints on the scales ``alpha`` and
    ``sqrt(alpha)`` of :func:`sgd_P2`; the range stops where ``P2`` has dropped by
    ``exp(-80)`` from its value at ``cot theta``. Independent of :func:`sgd_lambda`.

    Parameters
    ----------
    theta : array_like
        Polar angle, radians, in ``[0, pi/2)``; ``|theta|`` is used, ``Lambda = inf`` for
        ``|theta| >= pi/2``.
    alpha, p : array_like
        SGD parameters (see :func:`sgd_K`).

    Returns
    -------
    Lambda : ndarray
        float64, broadcast shape of the inputs. About 10 ms per point.

    Notes
    -----
    Supplemental material of Bagher et al. (2012), definition of ``Lambda``.
    """
    theta, alpha, p = np.broadcast_arrays(
        *(np.asarray(v, dtype=float) for v in (np.abs(theta), alpha, p))
    )
    out = np.empty(theta.shape)
    for i, (th, al, pp) in enumerate(zip(theta.flat, alpha.flat, p.flat, strict=True)):
        if th >= 0.5 * np.pi:
            out.flat[i] = np.inf
            continue
        if th == 0.0:
            out.flat[i] = 0.0
            continue
        tan, a = np.tan(th), 1.0 / np.tan(th)
        hi = np.sqrt(a * a + 80.0 * al)
        points = [a + c * al for c in (0.3, 1.0, 3.0, 10.0, 30.0)]
        points += [np.sqrt(a * a + k * al) for k in (0.01, 0.1, 1.0, 4.0, 16.0)]
        points = sorted(x for x in points if a < x < hi)
        val, _ = integrate.quad(
            lambda r, tan=tan, al=al, pp=pp: (r * tan - 1.0) * sgd_P2(r, al, pp),
            a,
            hi,
            points=points,
            epsabs=0.0,
            epsrel=1e-11,
            limit=400,
        )
        out.flat[i] = val
    return out
