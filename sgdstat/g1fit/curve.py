"""The G1 approximation in the coordinates of its fits, and the fit result.

Parametrisation and equivalent parameters
-----------------------------------------
With ``D = pi/2 - theta0``, ``s = (theta - theta0) / D`` and ``L = ln(1 + 1/lambda)``,
the definition of ``theta0`` gives ``c D**k = L``, so the curve is exactly::

    G1 ~ 1 - lambda * expm1(L s**k),   s in [0, 1] on [theta0, pi/2]

It depends on ``(lambda, theta0, k)`` only; ``c = L / D**k`` is a derived scale. This is
why the published ``log c`` spans 117 decades: ``log c = log L - k log D`` is ``k``
times the log of an O(1) number, so moderate changes of ``theta0`` at large ``k`` move
``c`` by many decades while the curve hardly changes. The optimiser works in
``z = (ln lambda, ln b, ln k)`` with the grazing rate ``b = k / D``: with
``w = pi/2 - theta``, ``s**k = (1 - w b / k)**k -> exp(-w b)`` as ``k -> inf``, so

* for large ``k`` the curve depends on ``(lambda, b)`` only, up to ``O(w**2 b**2 / k)``;
  pairs ``(k, theta0)`` with the same ``k / (pi/2 - theta0)`` are effectively equivalent
  (for large ``k``, ``c`` matters only through ``theta0``, and ``theta0`` only through
  ``b``), which keeps that valley axis-aligned in ``z``;
* for ``lambda >> 1``, ``L = 1/lambda + O(lambda**-2)`` and the curve tends to
  ``1 - s**k``: large ``lambda`` are equivalent up to ``O(1/lambda)``;
* for ``lambda -> 0`` (``L -> inf``) and ``k -> inf`` together, the curve tends to
  ``1 - exp(-L (1 - exp(-w b)))``, a two-parameter family; some minimax optima of the
  exact SGD curves lie towards that corner, and so do published rows (``lambda`` down
  to 5e-8, ``k`` up to 856).

Because optima can sit at infinity along these directions, the fit is bounded:
``lambda`` in :data:`LAMBDA_BOUNDS`, ``k`` in :data:`K_BOUNDS`, ``b`` in
:data:`B_BOUNDS`, and ``|log10 c| <= ``:data:`LOG10_C_MAX` so that ``c`` is a finite,
normal float64 (the reported ``(lambda, c, k)`` can be plugged into any float64
implementation of the formula). ``theta0`` is not bounded: it is often negative, and
below ``-pi/2`` where the curve is in its exponential (large ``k``) regime.

Angles in radians.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy import integrate

__all__ = ["LAMBDA_BOUNDS", "K_BOUNDS", "B_BOUNDS", "LOG10_C_MAX", "G1Fit", "theta_grid"]

LAMBDA_BOUNDS = (1e-9, 1e9)
"""Bounds of lambda (dimensionless); the published values span 4.5e-8 .. 1.5e7."""
K_BOUNDS = (1.0, 1000.0)
"""Bounds of the exponent k; the published values span 5.6 .. 856."""
B_BOUNDS = (1e-3, 1e8)
"""Bounds of the grazing rate ``b = k / (pi/2 - theta0)``, 1/rad."""
LOG10_C_MAX = 300.0
"""Largest allowed ``|log10 c|``, so that ``c`` is a normal float64."""

_HALF_PI = 0.5 * np.pi
_LN10 = np.log(10.0)
_LO = np.log([LAMBDA_BOUNDS[0], B_BOUNDS[0], K_BOUNDS[0]])
_HI = np.log([LAMBDA_BOUNDS[1], B_BOUNDS[1], K_BOUNDS[1]])
#: A max error this small is exact up to rounding (G1 is in [0, 1]).
_EXACT = 1e-13


@dataclass(frozen=True)
class G1Fit:
    """Fitted G1 approximation for one ``(alpha, p)``.

    Attributes
    ----------
    lam : float
        lambda (``lambda`` is a Python keyword; :meth:`to_dict` uses ``"lambda"``).
    c : float
        c, rad**-k (finite: ``|log10 c| <= LOG10_C_MAX``).
    log10_c : float
        log10 of c, computed without forming c.
    k : float
        Exponent k.
    theta0 : float
        Onset angle, radians (may be negative).
    max_err : float
        Maximum absolute error against the target over the grid.
    rms_err : float
        Continuous RMS error over ``[0, pi/2]`` (trapezoid rule on the grid).
    n_starts : int
        Number of local optimisations run.
    status : str
        ``"converged"`` when the minimax polish converged with the maximum over the whole
        grid attained on its active set (or the max error is at rounding level, below
        1e-13); otherwise a short reason, e.g.
        ``"slsqp: Iteration limit reached"`` (the best point found is still returned).
    """

    lam: float
    c: float
    log10_c: float
    k: float
    theta0: float
    max_err: float
    rms_err: float
    n_starts: int
    status: str

    def to_dict(self) -> dict:
        """The fields as a dict with keys ``lambda, c, log10_c, k, theta0, max_err,
        rms_err, n_starts, status``."""
        return {
            "lambda": self.lam,
            "c": self.c,
            "log10_c": self.log10_c,
            "k": self.k,
            "theta0": self.theta0,
            "max_err": self.max_err,
            "rms_err": self.rms_err,
            "n_starts": self.n_starts,
            "status": self.status,
        }



def theta_grid(n_uniform: int = 1025, n_log: int = 1024, w_min: float = 1e-7) -> np.ndarray:
    """The dense evaluation grid on ``[0, pi/2]``, ascending, radians.

    The union of ``n_uniform`` equispaced angles and ``n_log`` angles whose distance to
    grazing ``pi/2 - theta`` is geometric from ``w_min`` to ``pi/2``, plus ``pi/2``.
    The geometric part resolves the drop of G1 near grazing, which for the smallest
    published ``alpha`` (1.6e-5) happens within about 1e-3 rad of ``pi/2``.

    Parameters
    ----------
    n_uniform : int
        Number of equispaced angles (including both ends).
    n_log : int
        Number of angles geometric in ``pi/2 - theta``.
    w_min : float
        Smallest positive ``pi/2 - theta``, radians.

    Returns
    -------
    theta : ndarray, shape (n,)
        Unique sorted angles, ``theta[0] = 0``, ``theta[-1] = pi/2``.
    """
    w = np.concatenate(
        [[0.0], np.geomspace(w_min, _HALF_PI, n_log), np.linspace(0.0, _HALF_PI, n_uniform)]
    )
    return np.unique(_HALF_PI - np.unique(w))


@lru_cache(maxsize=1)
def _default_theta() -> np.ndarray:
    grid = theta_grid()
    grid.setflags(write=False)
    return grid


def _shape(w, z, jac=True):
    """The approximation and its Jacobian in ``z = (ln lambda, ln b, ln k)``.

    ``w = pi/2 - theta``; ``g = 1 - lambda expm1(L t)``, ``t = s**k = (1 - w b/k)**k`` for
    ``w < k/b`` (``theta > theta0``), ``g = 1`` otherwise. Returns ``g`` (shape of ``w``)
    and, with ``jac``, ``J`` of shape ``w.shape + (3,)``.
    """
    lam, b, k = np.exp(z)
    ell = np.log1p(1.0 / lam)
    q = w * (b / k)
    inside = q < 1.0
    q = np.where(inside, q, 0.0)
    ln_t = k * np.log1p(-q)
    t = np.exp(ln_t)
    em1 = np.expm1(ell * t)
    g = np.where(inside, 1.0 - lam * em1, 1.0)
    if not jac:
        return g
    e = em1 + 1.0
    kq_s = k * q / (1.0 - q)
    dg_dln_t = -lam * ell * e * t
    jac_z = np.stack(
        [
            -lam * em1 + lam * e * t / (lam + 1.0),
            -dg_dln_t * kq_s,
            dg_dln_t * (ln_t + kq_s),
        ],
        axis=-1,
    )
    return g, np.where(inside[..., None], jac_z, 0.0)


def _log_c(z):
    """Natural log of c for ``z = (ln lambda, ln b, ln k)`` and its gradient."""
    lam, b, k = np.exp(z)
    ell = np.log1p(1.0 / lam)
    ln_d = z[2] - z[1]
    grad = np.array([-1.0 / ((lam + 1.0) * ell), k, -k * (ln_d + 1.0)])
    return np.log(ell) - k * ln_d, grad


def _z_from_params(lam, k, theta0):
    return np.log([lam, k / (_HALF_PI - theta0), k])


def _rms(theta, r):
    return float(np.sqrt(integrate.trapezoid(r * r, theta) / (theta[-1] - theta[0])))


def _check_curve(theta, target):
    theta = np.asarray(theta, dtype=float)
    target = np.asarray(target, dtype=float)
    if theta.ndim != 1 or theta.shape != target.shape or theta.size < 8:
        raise ValueError("theta and target must be 1-D arrays of the same length (>= 8)")
    if not (np.all(np.isfinite(theta)) and np.all(np.isfinite(target))):
        raise ValueError("theta and target must be finite")
    if np.any(np.diff(theta) <= 0) or theta[0] < 0 or theta[-1] > _HALF_PI:
        raise ValueError("theta must be strictly increasing within [0, pi/2]")
    return theta, target



def _feasible(z, rtol=1e-9):
    """Whether ``z`` meets ``|log10 c| <= LOG10_C_MAX``."""
    return abs(_log_c(z)[0]) <= LOG10_C_MAX * _LN10 * (1 + rtol)



def _result(theta, y, z, n_starts, status):
    lam, b, k = np.exp(z)
    theta0 = _HALF_PI - k / b
    r = _shape(_HALF_PI - theta, z, jac=False) - y
    log10_c = _log_c(z)[0] / _LN10
    return G1Fit(
        lam=float(lam),
        c=float(np.power(10.0, log10_c)),
        log10_c=float(log10_c),
        k=float(k),
        theta0=float(theta0),
        max_err=float(np.abs(r).max()),
        rms_err=_rms(theta, r),
        n_starts=int(n_starts),
        status=status,
    )

