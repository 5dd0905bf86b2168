"""Second-order control variate that makes a subsample log-likelihood track the full one.

The sampler evaluates the likelihood on a stratified subsample for speed. Used alone,
the subsample moves the posterior mode by about ``sqrt(n_eff / n_sub)`` posterior
standard deviations, which is far outside the intervals when the data are nearly
independent (``n_eff`` close to ``n``). Following the difference estimator of Quiroz,
Kohn, Villani & Tran (JASA 2019) and Bardenet, Doucet & Holmes (JMLR 2017), we add the
second-order Taylor expansion of ``l_full - l_sub`` around the mode ``z_hat`` of the
sampled density (:mod:`sgdstat.posterior.mode`; the maximum-likelihood point when there
is no prior), computed once with exact derivatives:

    l_cv(z) = l_sub(z) + D0 + D1 . (z - z_hat) + (z - z_hat)^T D2 (z - z_hat) / 2,

with ``D0, D1, D2`` the value, gradient and Hessian of ``l_full - l_sub`` at ``z_hat``
in the sampler's unconstrained coordinates. ``l_cv`` equals ``l_full`` to second order:
its error is the third-order remainder of the difference, negligible at the scale of a
concentrated posterior, so the posterior is centred on the full-data likelihood while
each step costs only the subsample.

The expansion is only valid near ``z_hat``; far away an unbounded quadratic could create
spurious modes at infinity. The correction is therefore tapered by a smooth weight of
the posterior Mahalanobis radius ``r = sqrt(dz^T C^-1 dz)`` (``C`` the Laplace
covariance of the tempered posterior): full for ``r <= r_inner`` (default 8, far
outside the posterior bulk of a 7-parameter model, whose ``r`` rarely exceeds 5), and
falling smoothly (``cos^2``) to the constant ``D0`` at ``r_outer`` (default 16).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from sgdstat.backend import CASADI

__all__ = [
    "QuadraticCorrection",
    "loglike_derivative_fn",
    "loglike_derivatives",
    "quadratic_correction",
]


def loglike_derivative_fn(likelihood, engine: str = "auto"):
    """``z -> (value, gradient (d,), Hessian (d, d))`` of ``loglike(natural(z))`` (exact AD).

    Built once per likelihood, so repeated calls (a Newton search) pay only the
    evaluation. ``engine`` as for the fit (:data:`sgdstat.fit.mle.ENGINES`): the compiled
    objective's value, gradient and Hessian in box coordinates, turned into
    ``-loglike``'s (:func:`~sgdstat.fit.laplace.nll_box_derivatives`) and chained to
    ``z`` (:func:`~sgdstat.fit.laplace.derivatives_box_to_z`); or CasADi AD of the
    symbolic log-likelihood (``"symbolic"``, or ``"auto"`` without a compiler).
    """
    from sgdstat.fit.laplace import derivatives_box_to_z, nll_box_derivatives
    from sgdstat.fit.likelihood import loglike_from_objective
    from sgdstat.fit.mle import _compiled_objective

    space = likelihood.space
    compiled = _compiled_objective(likelihood, engine)
    if compiled is not None:
        k = len(space.model_names) if likelihood.kind != "student_t_cbrt" else None

        def derivatives(z):
            nat = {n: float(np.asarray(v).reshape(-1)[0])
                   for n, v in space.to_natural(np.asarray(z, float)).items()}
            objective, g, h = compiled.evaluate(space.to_box(nat))
            # the Gaussian objectives do not involve sigma: keep the model rows only
            grad_y, hess_y = nll_box_derivatives(likelihood, nat, g[:k], h[:k, :k],
                                                 objective=objective)
            grad, hess = derivatives_box_to_z(space, z, grad_y, hess_y)
            value = loglike_from_objective(likelihood.kind, objective, nat.get("sigma"),
                                           likelihood.total_weight)
            return float(value), -grad, -hess

        return derivatives
    zs = ca.MX.sym("z", space.ndim)
    ll = likelihood.loglike(space.to_natural(zs, xp=CASADI), xp=CASADI)
    hess, grad = ca.hessian(ll, zs)
    f = ca.Function("ll_derivatives", [zs], [ll, grad, hess])

    def symbolic(z):
        value, g, h = f(np.asarray(z, dtype=float))
        h = np.asarray(h, dtype=float)
        return float(value), np.asarray(g, dtype=float).ravel(), 0.5 * (h + h.T)

    return symbolic


def loglike_derivatives(likelihood, z, engine: str = "auto") -> tuple[float, np.ndarray,
                                                                    np.ndarray]:
    """Value, gradient (d,) and Hessian (d, d) of ``loglike(natural(z))`` at one ``z``
    (:func:`loglike_derivative_fn`)."""
    return loglike_derivative_fn(likelihood, engine)(z)


@dataclass(frozen=True)
class QuadraticCorrection:
    """``c(z) = D0 + D1.(z - z_hat) + (z - z_hat)^T D2 (z - z_hat) / 2``.

    Attributes
    ----------
    z_hat : ndarray, shape (d,)
    d0 : float
    d1 : ndarray, shape (d,)
    d2 : ndarray, shape (d, d)
    """

    z_hat: np.ndarray
    d0: float
    d1: np.ndarray
    d2: np.ndarray
    precision: np.ndarray | None = None
    r_inner: float = 8.0
    r_outer: float = 16.0

    def taper(self, dz) -> np.ndarray:
        """Weight in [0, 1] of the non-constant terms at offsets ``dz`` (n, d)."""
        if self.precision is None:
            return np.ones(dz.shape[0])
        r = np.sqrt(np.maximum(np.einsum("ni,ij,nj->n", dz, self.precision, dz), 0.0))
        t = np.clip((r - self.r_inner) / (self.r_outer - self.r_inner), 0.0, 1.0)
        return np.cos(0.5 * np.pi * t) ** 2

    def __call__(self, z) -> np.ndarray:
        """Correction at ``z`` of shape (n, d) (or (d,)); returns shape (n,)."""
        dz = np.atleast_2d(np.asarray(z, dtype=float)) - self.z_hat
        local = dz @ self.d1 + 0.5 * np.einsum("ni,ij,nj->n", dz, self.d2, dz)
        return self.d0 + self.taper(dz) * local

    def as_dict(self) -> dict:
        """JSON-friendly summary (size of the correction terms)."""
        return {
            "d0": float(self.d0),
            "d1_norm": float(np.linalg.norm(self.d1)),
            "d2_norm": float(np.linalg.norm(self.d2)),
        }


def quadratic_correction(full, sub, z_hat, cov=None, *, engine: str = "auto",
                         full_at=None) -> QuadraticCorrection:
    """Control variate for ``sub`` (subsample likelihood) against ``full`` around ``z_hat``.

    Parameters
    ----------
    full, sub : sgdstat.fit.likelihood.Likelihood
        Likelihoods of all samples and of the subsample (same model, kind and space).
    z_hat : array_like, shape (d,)
        Expansion point in unconstrained coordinates (the sampler uses the mode of the
        density it samples, :func:`sgdstat.posterior.mode.posterior_mode`).
    cov : array_like, shape (d, d), optional
        Covariance of the posterior around ``z_hat`` (the Laplace covariance divided by
        the temper factor), which sets the taper radius; None: no taper.
    engine : str
        Derivative engine of :func:`loglike_derivatives`.
    full_at : tuple, optional
        ``(value, gradient, Hessian)`` of ``full`` at ``z_hat`` when already known
        (:class:`sgdstat.posterior.mode.PosteriorMode` has them).
    """
    z_hat = np.asarray(z_hat, dtype=float)
    vf, gf, hf = full_at if full_at is not None else loglike_derivatives(full, z_hat, engine)
    vs, gs, hs = loglike_derivatives(sub, z_hat, engine)
    precision = None
    if cov is not None:
        w, v = np.linalg.eigh(0.5 * (np.asarray(cov, float) + np.asarray(cov, float).T))
        w = np.maximum(w, 1e-12 * max(float(w.max()), 1e-300))
        precision = (v / w) @ v.T
    return QuadraticCorrection(
        z_hat=z_hat, d0=vf - vs, d1=gf - gs, d2=hf - hs, precision=precision
    )
