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

__all__ = ["LaplaceApproximation", "nll_hessian", "laplace_approximation"]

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


def laplace_approximation(likelihood, natural: dict) -> LaplaceApproximation:
    """Laplace approximation of the likelihood at ``natural`` (model and noise parameters).

    Parameters
    ----------
    likelihood : Likelihood
    natural : dict
        The maximum-likelihood point (all of ``likelihood.space.names``).
    """
    space = likelihood.space
    z = space.to_unconstrained({n: natural[n] for n in space.names})
    h = nll_hessian(likelihood, z)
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
