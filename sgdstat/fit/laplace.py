"""Laplace approximation at the maximum-likelihood point, in unconstrained coordinates.

With ``z`` the unconstrained coordinates of :class:`~sgdstat.fit.transforms.ParameterSpace`
(model and noise parameters) and ``NLL(z) = -loglike(natural(z))`` (weighted, not
normalised), the Laplace covariance is ``H^-1`` with ``H`` the exact Hessian of ``NLL``
at ``z_hat`` (CasADi AD). Standard errors in natural units follow by the delta method,
``sqrt(diag(J H^-1 J^T))`` with ``J = d natural / d z`` (analytic,
:meth:`ParameterSpace.dnatural_dz`).

Parameters on a bound. ``z_hat`` is the optimum moved ``margin`` into the interior
(:meth:`ParameterSpace.to_unconstrained`). The Hessian in ``z`` then contains
``(dx/dz) dNLL/dx``, the slope of the likelihood against the bound times the small
``dx/dz``; it is positive there (the bound is active because ``NLL`` decreases towards
it), so the ``z`` variance of such a coordinate is large (the posterior is flat in ``z``
towards the bound) while its natural standard error is small. The Laplace approximation
is not meant to be accurate for those coordinates; it gives the sampler a sensible scale.

A Hessian that is not positive definite (non-identifiable directions, e.g. the lobe of a
channel with ``rho_s = 0``) is reported (``positive_definite = False``); the covariance is
then built from the eigen-decomposition with eigenvalues raised to
``1e-12 * max |eigenvalue|``, which is finite but not a valid Laplace approximation.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from sgdstat.backend import CASADI

__all__ = [
    "LaplaceApproximation",
    "nll_hessian",
    "nll_box_derivatives",
    "derivatives_box_to_z",
    "hessian_box_to_z",
    "laplace_approximation",
]

_EIG_FLOOR = 1e-12


@dataclass
class LaplaceApproximation:
    """Laplace approximation in unconstrained coordinates.

    Attributes
    ----------
    names : tuple of str
        Coordinate names (``space.names``).
    z : ndarray, shape (d,)
        Mode in unconstrained coordinates.
    hessian : ndarray, shape (d, d)
        Hessian of the negative log-likelihood at ``z``.
    covariance : ndarray, shape (d, d)
        ``hessian^-1`` (regularised when not positive definite).
    std_errors : ndarray, shape (d,)
        Delta-method standard errors in natural units.
    positive_definite : bool
    """

    names: tuple
    z: np.ndarray
    hessian: np.ndarray
    covariance: np.ndarray
    std_errors: np.ndarray
    positive_definite: bool


def nll_hessian(likelihood, z) -> np.ndarray:
    """Exact Hessian of ``-loglike(natural(z))`` at ``z`` (shape (d,)), shape (d, d)."""
    space = likelihood.space
    zs = ca.MX.sym("z", space.ndim)
    nll = -likelihood.loglike(space.to_natural(zs, xp=CASADI), xp=CASADI)
    hess = ca.Function("H", [zs], [ca.hessian(nll, zs)[0]])
    h = np.asarray(hess(np.asarray(z, float)))
    return 0.5 * (h + h.T)


def nll_box_derivatives(likelihood, natural: dict, obj_grad, obj_hess, *, objective=None):
    """Gradient and Hessian of ``-loglike`` in the full box coordinates from the objective's.

    Parameters
    ----------
    likelihood : Likelihood
    natural : dict
        Point (all of ``space.names``; ``sigma`` > 0).
    obj_grad, obj_hess : array_like, shapes (k,), (k, k)
        Gradient and Hessian of :meth:`Likelihood.objective` in the box coordinates the fit
        optimised: the model parameters for the Gaussian kinds, all names for Student-t.
    objective : float, optional
        The objective at ``natural`` when already known (Gaussian kinds).

    Returns
    -------
    grad, hess : ndarray, shapes (d,), (d, d)
        In the box coordinates of all of ``space.names``. ``sigma`` is raised to the
        space's ``margin`` (as :meth:`ParameterSpace.to_unconstrained` does). For the
        Gaussian kinds, with
        ``S`` the objective, ``W`` the total weight and ``s = log sigma``,
        ``-loglike = W s + W S exp(-2 s) + W log(2 pi) / 2``, which gives the ``s`` rows
        in closed form.
    """
    g = np.asarray(obj_grad, float)
    h = np.asarray(obj_hess, float)
    w = likelihood.total_weight
    if likelihood.kind == "student_t_cbrt":
        return w * g, w * h
    sig2 = max(float(natural["sigma"]), likelihood.space.margin) ** 2
    if objective is None:
        objective = float(likelihood.objective(natural))
    k = g.size
    grad = np.zeros(k + 1)
    hess = np.zeros((k + 1, k + 1))
    grad[:k] = w * g / sig2
    grad[k] = w - 2.0 * w * objective / sig2
    hess[:k, :k] = w * h / sig2
    hess[:k, k] = hess[k, :k] = -2.0 * w * g / sig2
    hess[k, k] = 4.0 * w * objective / sig2
    return grad, hess


def derivatives_box_to_z(space, z, grad_y, hess_y) -> tuple[np.ndarray, np.ndarray]:
    """Gradient and Hessian in ``z`` of a function with box-coordinate gradient ``grad_y``
    and Hessian ``hess_y`` at ``z``.

    ``g_z = J^T g_y`` and ``H_z = J^T H_y J + sum_j g_j d^2 y_j / dz^2`` with ``y(z)`` the
    box coordinates of ``natural(z)``, evaluated by CasADi on the (small) transform graph
    only.
    """
    zs = ca.SX.sym("z", space.ndim)
    nat = space.to_natural(zs, xp=CASADI)
    y = ca.vertcat(*[ca.log(nat[n]) if n in space.log_scale else nat[n] for n in space.names])
    y0 = ca.Function("y", [zs], [y])(np.asarray(z, float))
    dy = y - y0
    q = ca.dot(ca.DM(grad_y), dy) + 0.5 * ca.mtimes([dy.T, ca.DM(hess_y), dy])
    hess, grad = ca.hessian(q, zs)
    g, h = (np.asarray(v) for v in ca.Function("gH", [zs], [grad, hess])(np.asarray(z, float)))
    return g.reshape(-1), 0.5 * (h + h.T)


def hessian_box_to_z(space, z, grad_y, hess_y) -> np.ndarray:
    """Hessian in ``z`` of a function with box-coordinate gradient ``grad_y``, Hessian
    ``hess_y`` (:func:`derivatives_box_to_z`)."""
    return derivatives_box_to_z(space, z, grad_y, hess_y)[1]


def laplace_approximation(likelihood, natural: dict, *, box_derivatives=None
                          ) -> LaplaceApproximation:
    """Laplace approximation of the likelihood at ``natural`` (model and noise parameters).

    Parameters
    ----------
    likelihood : Likelihood
    natural : dict
        The maximum-likelihood point (all of ``likelihood.space.names``).
    box_derivatives : tuple of ndarray, optional
        ``(grad, hess)`` of ``-loglike`` in the box coordinates of all names
        (:func:`nll_box_derivatives`), e.g. from the fit's own exact Hessian; the ``z``
        Hessian then follows by the chain rule (:func:`hessian_box_to_z`) without a new
        derivative graph over the data. Default: :func:`nll_hessian` directly in ``z``.
    """
    space = likelihood.space
    z = space.to_unconstrained({n: natural[n] for n in space.names})
    if box_derivatives is None:
        h = nll_hessian(likelihood, z)
    else:
        h = hessian_box_to_z(space, z, *box_derivatives)
    try:
        chol = np.linalg.cholesky(h)
        inv_l = np.linalg.inv(chol)
        cov = inv_l.T @ inv_l
        pd = True
    except np.linalg.LinAlgError:
        lam, vec = np.linalg.eigh(h)
        floor = _EIG_FLOOR * np.max(np.abs(lam))
        cov = (vec / np.maximum(lam, floor)) @ vec.T
        pd = False
    jac = space.dnatural_dz(z)
    se = np.sqrt(np.maximum(np.diag(jac @ cov @ jac.T), 0.0))
    return LaplaceApproximation(space.names, z, h, cov, se, pd)
