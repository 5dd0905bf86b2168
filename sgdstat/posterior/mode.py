"""Mode and Laplace covariance of the sampled density, in the sampler's coordinates.

The sampler's walkers, its ``laplace`` proposal and its control variate need a centre and
a scale of the density it samples (:mod:`sgdstat.posterior.density`),

    f(y) = temper * loglike_full(u(y)) + log prior(theta(y)) + log |det d theta / d y|,

in the box coordinates ``y``, with ``u(y)`` the likelihood point (``y`` adjusted by the
sandwich map where there is one). :func:`posterior_mode` finds the maximum of ``f`` by a
damped Newton iteration with the exact full-data log-likelihood derivatives
(:func:`~sgdstat.posterior.control_variate.loglike_derivative_fn`, chained through the
linear adjustment: :func:`likelihood_derivatives`); the prior and Jacobian part is
differentiated by central differences (a sum of a few smooth scalar terms, step
``1e-4``), and treated as flat where the difference stencil leaves the prior support.
Where the maximum is on the boundary of the support (a fit on a bound whose likelihood
still rises outside it), the iteration stops at the best point it reaches inside, reported
as not converged; its Laplace covariance (eigenvalues of ``-H`` in absolute value) is still
the scale the walkers start from.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["PosteriorMode", "likelihood_derivatives", "posterior_mode"]

_FD_STEP = 1e-4
_EIG_FLOOR = 1e-10


@dataclass(frozen=True)
class PosteriorMode:
    """Result of :func:`posterior_mode`.

    Attributes
    ----------
    z : ndarray, shape (d,)
        Best point found (the mode when ``converged``), the sampler's coordinates ``y``.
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


def likelihood_derivatives(full, post, *, engine: str = "auto"):
    """``x -> (value, gradient, Hessian)`` of ``post.temper * loglike_full(u(x))`` in the
    sampler's coordinates.

    Parameters
    ----------
    full : sgdstat.fit.likelihood.Likelihood
        Likelihood of all samples.
    post : sgdstat.posterior.density.LogPosterior
        Supplies ``temper`` and the adjustment of the likelihood point.
    engine : str
        Derivative engine (:func:`~sgdstat.posterior.control_variate.loglike_derivative_fn`).
    """
    from sgdstat.posterior.control_variate import loglike_derivative_fn

    derivatives = loglike_derivative_fn(full, engine, coords="box")
    temper = post.temper
    jacobian = post.coords.basis  # d u / d x before the projection
    if post.adjustment is not None:
        jacobian = jacobian @ post.adjustment.matrix

    def evaluate(x):
        value, g, h = derivatives(post.likelihood_point(np.asarray(x, float)[None, :])[0])
        return temper * value, temper * (jacobian.T @ g), temper * (jacobian.T @ h @ jacobian)

    return evaluate


def posterior_mode(full, post, z0, *, engine: str = "auto", max_iter: int = 50,
                   max_step: float = 4.0, tol: float = 1e-6) -> PosteriorMode:
    """Maximise ``f(y) = post.temper * loglike_full(u(y)) + prior + log-Jacobian`` from ``z0``.

    Damped Newton: the step ``(-H)^-1 g`` (eigenvalues in absolute value, so a saddle is
    left uphill) is shortened to at most ``max_step`` units of ``z`` and halved until
    ``f`` increases (Armijo, ``1e-4``).

    Parameters
    ----------
    full : sgdstat.fit.likelihood.Likelihood
        Likelihood of all samples.
    post : sgdstat.posterior.density.LogPosterior
        Supplies ``temper``, the adjustment and ``prior_and_jacobian`` (its own
        likelihood is not used).
    z0 : array_like, shape (d,)
        Start inside the prior support (the maximum-likelihood point moved inside), in
        the sampler's coordinates.
    engine : str
        Derivative engine (:func:`likelihood_derivatives`).
    max_iter : int
    max_step : float
        Longest step, in units of the coordinates.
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
    likelihood_part = likelihood_derivatives(full, post, engine=engine)

    def evaluate(z):
        ll, g, h = likelihood_part(z)
        pv, pg, ph = _prior_derivatives(post, z)
        return ll + pv, g + pg, h + ph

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
