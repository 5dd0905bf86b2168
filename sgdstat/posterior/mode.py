"""Mode and Laplace covariance of the sampled density, in the sampler's coordinates.

The sampler's walkers and its control variate need a centre and a scale of the density it
samples,

    f(z) = temper * loglike_full(natural(z)) + log prior(natural(z)) + log |det J(z)|,

in the unconstrained coordinates ``z``. The maximum-likelihood point is a poor centre
when the fit ends on a bound (half of the published materials have ``F0 = 0``,
``p = 0``, ``rho_s = 0`` or ``F0 - F1 = 1`` on some channel): it has to be moved
``margin`` into the interior, which puts it about 20 units of ``z`` out in a tail of
``f`` (the Jacobian term makes ``f`` fall off linearly there), and its Laplace
covariance is nearly singular along that coordinate. Walkers drawn from it start
hundreds of units of ``z`` away and take thousands of steps to come in, and a few stay
stuck on plateaus of the logistic transform. :func:`posterior_mode` instead finds the
maximum of ``f`` itself, which is finite whenever the prior is proper, by a damped
Newton iteration with the exact full-data log-likelihood derivatives
(:func:`~sgdstat.posterior.control_variate.loglike_derivative_fn`); the prior and
Jacobian part is differentiated by central differences (it is a sum of a few smooth
scalar terms, step ``1e-4`` in ``z``), and treated as flat where the difference stencil
leaves the prior support.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["PosteriorMode", "posterior_mode"]

_FD_STEP = 1e-4
_EIG_FLOOR = 1e-10


@dataclass(frozen=True)
class PosteriorMode:
    """Result of :func:`posterior_mode`.

    Attributes
    ----------
    z : ndarray, shape (d,)
        Best point found (the mode when ``converged``), unconstrained coordinates.
    covariance : ndarray, shape (d, d)
        ``(-H)^-1`` at ``z``, ``H`` the Hessian of ``f``; eigenvalues of ``-H`` are
        taken in absolute value and raised to ``1e-10`` of the largest.
    log_density : float
        ``f(z)``.
    iterations : int
        Newton steps taken.
    converged : bool
        Newton decrement ``g^T (-H)^-1 g / 2`` below ``tol`` with ``-H`` positive definite.
    """

    z: np.ndarray
    covariance: np.ndarray
    log_density: float
    iterations: int
    converged: bool

    def as_dict(self) -> dict:
        """JSON-friendly summary."""
        return {
            "iterations": int(self.iterations),
            "converged": bool(self.converged),
            "log_density": float(self.log_density),
        }


def _prior_derivatives(post, z):
    """Value, gradient and Hessian of ``post.prior_and_jacobian`` at ``z`` (central
    differences, one vectorised call); zero derivatives where a stencil point is outside
    the support."""
    d = z.size
    h = _FD_STEP
    eye = np.eye(d) * h
    pairs = [(i, j) for i in range(d) for j in range(i + 1, d)]
    points = [z[None, :], z + eye, z - eye]
    for signs in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
        points.append(np.array([z + signs[0] * eye[i] + signs[1] * eye[j] for i, j in pairs])
                      .reshape(-1, d))
    values = post.prior_and_jacobian(np.vstack(points))[0]
    f0 = values[0]
    if not np.all(np.isfinite(values)):
        return f0, np.zeros(d), np.zeros((d, d))
    plus, minus = values[1 : d + 1], values[d + 1 : 2 * d + 1]
    m = len(pairs)
    pp, pm, mp, mm = (values[2 * d + 1 + k * m : 2 * d + 1 + (k + 1) * m] for k in range(4))
    grad = (plus - minus) / (2 * h)
    hess = np.diag((plus - 2 * f0 + minus) / h**2)
    for k, (i, j) in enumerate(pairs):
        hess[i, j] = hess[j, i] = (pp[k] - pm[k] - mp[k] + mm[k]) / (4 * h**2)
    return f0, grad, hess


def _newton_step(grad, hess):
    """Step ``(-H)^-1 g`` with ``|eigenvalues|`` of ``-H`` floored, and ``(-H)^-1``."""
    w, v = np.linalg.eigh(-0.5 * (hess + hess.T))
    definite = bool(np.all(w > 0))
    w = np.maximum(np.abs(w), _EIG_FLOOR * max(float(np.max(np.abs(w))), 1e-300))
    inverse = (v / w) @ v.T
    return inverse @ grad, inverse, definite


def posterior_mode(full, post, z0, *, engine: str = "auto", max_iter: int = 50,
                   max_step: float = 4.0, tol: float = 1e-6) -> PosteriorMode:
    """Maximise ``f(z) = post.temper * loglike_full + prior + log-Jacobian`` from ``z0``.

    Damped Newton: the step ``(-H)^-1 g`` (eigenvalues in absolute value, so a saddle is
    left uphill) is shortened to at most ``max_step`` units of ``z`` and halved until
    ``f`` increases (Armijo, ``1e-4``).

    Parameters
    ----------
    full : sgdstat.fit.likelihood.Likelihood
        Likelihood of all samples.
    post : sgdstat.posterior.sampler.LogPosterior
        Supplies ``temper`` and ``prior_and_jacobian`` (its own likelihood is not used).
    z0 : array_like, shape (d,)
        Start inside the prior support (the maximum-likelihood point, moved inside).
    engine : str
        Derivative engine (:func:`~sgdstat.posterior.control_variate.loglike_derivative_fn`).
    max_iter : int
    max_step : float
        Longest step, in units of ``z``.
    tol : float
        Convergence threshold on the Newton decrement, in nats.

    Returns
    -------
    PosteriorMode

    Raises
    ------
    ValueError
        If ``f(z0)`` is not finite.
    """
    from sgdstat.posterior.control_variate import loglike_derivative_fn

    derivatives = loglike_derivative_fn(full, engine)
    temper = post.temper

    def evaluate(z):
        ll, g, h = derivatives(z)
        pv, pg, ph = _prior_derivatives(post, z)
        return temper * ll + pv, temper * g + pg, temper * h + ph

    z = np.asarray(z0, dtype=float).copy()
    f, g, h = evaluate(z)
    if not np.isfinite(f):
        raise ValueError("log density at the sampler's starting point is not finite")
    steps = 0
    for _ in range(max_iter):
        step, _, definite = _newton_step(g, h)
        slope = float(g @ step)
        if definite and slope / 2 < tol:
            break
        length = float(np.linalg.norm(step))
        if length > max_step:
            step, slope = step * (max_step / length), slope * (max_step / length)
        t = 1.0
        for _ in range(40):
            trial = evaluate(z + t * step)
            if np.isfinite(trial[0]) and trial[0] >= f + 1e-4 * t * slope:
                break
            t *= 0.5
        else:
            break  # no ascent along the step: rounding level, or a boundary of the support
        z = z + t * step
        f, g, h = trial
        steps += 1
    step, covariance, definite = _newton_step(g, h)
    converged = definite and float(g @ step) / 2 < tol
    return PosteriorMode(
        z=z,
        covariance=covariance,
        log_density=float(f),
        iterations=steps,
        converged=bool(converged),
    )
