"""Second-order control variate that makes a subsample log-likelihood track the full one.

The sampler evaluates the likelihood on a stratified subsample for speed. Used alone, a
subsample of ``n_sub`` of ``n`` samples moves the likelihood's maximum by about
``sqrt(n / n_sub)`` of its own standard deviations. Following the difference estimator
of Quiroz, Kohn, Villani & Tran (JASA 2019) and Bardenet, Doucet & Holmes (JMLR 2017), we
add the second-order Taylor expansion of ``l_full - l_sub`` around a point ``u_hat``,
computed once with exact derivatives, in the box coordinates ``u`` (``log x`` for the
scale parameters, ``x`` for the others) of the likelihood point
(:mod:`sgdstat.posterior.density`):

    l_cv(u) = l_sub(u) + D0 + D1 . du + du^T D2 du / 2,   du = u - u_hat,

with ``D0, D1, D2`` the value, gradient and Hessian of ``l_full - l_sub`` at ``u_hat``.
``l_cv`` equals ``l_full`` to second order: its error is the third-order remainder of the
difference. With the sandwich adjustment of :mod:`sgdstat.posterior.scale` the sampler's
likelihood points stay within the iid posterior's reach of the fit, where that remainder
is far below a nat; whether it is, is measured after every run against the full data
(:mod:`sgdstat.posterior.exactness`). The expansion is in box coordinates rather than in
the sampler's ``z`` because the difference is smooth in the natural parameters: near a
bound ``z`` is the logarithm of the distance to it (near ``F0 = 0`` the quadratic in ``z``
misses the difference by hundreds of nats where the one in box coordinates misses it by a
fraction of one: ``docs/results.md``, "Posterior").

Far from ``u_hat`` neither an unbounded quadratic nor the raw subsample can be trusted
(far out the raw subsample likelihood can lie far above the true maximum, which gave an
earlier version's walkers a spurious mode: ``docs/results.md``, "Posterior"). The
corrected likelihood is therefore blended, by a smooth weight of the Mahalanobis radius
``r = sqrt(du^T P du)`` (``P`` the curvature of the tempered full-data likelihood at
``u_hat``), into the full data's own second-order expansion
``q(u) = L0 + L1 . du + du^T L2 du / 2`` (``L2`` made negative definite), which falls
off in every direction: weight 1 for ``r <= r_inner`` (default 8, far outside the bulk
of a 7-parameter posterior, whose ``r`` rarely exceeds 5), falling smoothly (``cos^2``)
to 0 at ``r_outer`` (default 16).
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
    "negative_definite",
    "quadratic_correction",
]


def loglike_derivative_fn(likelihood, engine: str = "auto", *, coords: str = "z"):
    """``x -> (value, gradient (d,), Hessian (d, d))`` of the log-likelihood (exact AD).

    Built once per likelihood, so repeated calls (a Newton search) pay only the
    evaluation. The point ``x`` and the derivatives are in the unconstrained coordinates
    ``z`` (``coords="z"``) or in the box coordinates ``y`` (``coords="box"``: ``log x``
    for the scale parameters, ``x`` for the others; points on a bound are taken as they
    are). ``engine`` as for the fit (:data:`sgdstat.fit.cbuild.ENGINES`): the compiled
    objective's value, gradient and Hessian in box coordinates, turned into
    ``-loglike``'s (:func:`~sgdstat.fit.laplace.nll_box_derivatives`) and for ``z``
    chained (:func:`~sgdstat.fit.laplace.derivatives_box_to_z`); or CasADi AD of the
    symbolic log-likelihood (``"symbolic"``, or ``"auto"`` without a compiler).
    """
    from sgdstat.fit.ipopt import compiled_objective
    from sgdstat.fit.laplace import derivatives_box_to_z, nll_box_derivatives
    from sgdstat.fit.likelihood import loglike_from_objective

    if coords not in ("z", "box"):
        raise ValueError(f"coords must be 'z' or 'box', got {coords!r}")
    space = likelihood.space

    def natural_of(x):
        x = np.asarray(x, dtype=float)
        nat = space.to_natural(x) if coords == "z" else space.box_to_natural(x)
        return {n: float(np.asarray(v).reshape(-1)[0]) for n, v in nat.items()}

    compiled = compiled_objective(likelihood, engine)
    if compiled is not None:
        k = len(space.model_names) if likelihood.kind != "student_t_cbrt" else None

        def derivatives(x):
            nat = natural_of(x)
            objective, g, h = compiled.evaluate(space.to_box(nat))
            # the Gaussian objectives do not involve sigma: keep the model rows only
            grad, hess = nll_box_derivatives(likelihood, nat, g[:k], h[:k, :k],
                                             objective=objective)
            if coords == "z":
                grad, hess = derivatives_box_to_z(space, x, grad, hess)
            value = loglike_from_objective(likelihood.kind, objective, nat.get("sigma"),
                                           likelihood.total_weight)
            return float(value), -grad, -hess

        return derivatives
    xs = ca.MX.sym(coords, space.ndim)
    nat = space.to_natural(xs, xp=CASADI) if coords == "z" else space.box_to_natural(
        xs, xp=CASADI)
    ll = likelihood.loglike(nat, xp=CASADI)
    hess, grad = ca.hessian(ll, xs)
    f = ca.Function("ll_derivatives", [xs], [ll, grad, hess])

    def symbolic(x):
        value, g, h = f(np.asarray(x, dtype=float))
        h = np.asarray(h, dtype=float)
        return float(value), np.asarray(g, dtype=float).ravel(), 0.5 * (h + h.T)

    return symbolic


def loglike_derivatives(likelihood, x, engine: str = "auto", *, coords: str = "z"
                        ) -> tuple[float, np.ndarray, np.ndarray]:
    """Value, gradient (d,) and Hessian (d, d) of ``loglike`` at one point ``x`` in
    ``coords`` (:func:`loglike_derivative_fn`)."""
    return loglike_derivative_fn(likelihood, engine, coords=coords)(x)


@dataclass(frozen=True)
class QuadraticCorrection:
    """Corrected subsample log-likelihood (module docstring).

    ``l_cv(u) = w (l_sub + D0 + D1.du + du^T D2 du / 2) + (1 - w) q(du)`` at box
    coordinates ``u`` with ``du = u - u_hat``, ``w`` the taper and
    ``q(du) = L0 + L1.du + du^T L2 du / 2`` the full data's expansion.

    Attributes
    ----------
    u_hat : ndarray, shape (d,)
        Expansion point, box coordinates.
    d0 : float
    d1 : ndarray, shape (d,)
    d2 : ndarray, shape (d, d)
        Value, gradient and Hessian of ``l_full - l_sub`` at ``u_hat``.
    l0 : float
    l1 : ndarray, shape (d,)
    l2 : ndarray, shape (d, d)
        Those of ``l_full``, ``l2`` with its eigenvalues made negative (``-|lambda|``,
        at least ``1e-12`` of the largest).
    precision : ndarray, shape (d, d), optional
        The taper's metric in box coordinates (the curvature of the tempered full-data
        likelihood); None: no taper.
    """

    u_hat: np.ndarray
    d0: float
    d1: np.ndarray
    d2: np.ndarray
    l0: float
    l1: np.ndarray
    l2: np.ndarray
    precision: np.ndarray | None = None
    r_inner: float = 8.0
    r_outer: float = 16.0

    def taper(self, du) -> np.ndarray:
        """Weight in [0, 1] of the corrected subsample at offsets ``du`` (n, d)."""
        if self.precision is None:
            return np.ones(du.shape[0])
        r = np.sqrt(np.maximum(np.sum((du @ self.precision) * du, axis=1), 0.0))
        t = np.clip((r - self.r_inner) / (self.r_outer - self.r_inner), 0.0, 1.0)
        return np.where(t < 1.0, np.cos(0.5 * np.pi * t) ** 2, 0.0)  # exactly 0 outside

    @staticmethod
    def _quadratic(c0, c1, c2, du):
        return c0 + du @ c1 + 0.5 * np.sum((du @ c2) * du, axis=1)

    def full_expansion(self, u) -> np.ndarray:
        """``q``: the full data's expansion at box points ``u`` (n, d), shape (n,)."""
        return self._quadratic(self.l0, self.l1, self.l2, np.atleast_2d(u) - self.u_hat)

    def __call__(self, u, loglike_sub) -> np.ndarray:
        """``l_cv`` at box points ``u`` (n, d) from the subsample log-likelihood there."""
        du = np.atleast_2d(np.asarray(u, dtype=float)) - self.u_hat
        w = self.taper(du)
        out = self._quadratic(self.l0, self.l1, self.l2, du)
        inner = w > 0  # beyond r_outer the subsample value is not used (it may be -inf)
        if np.any(inner):
            sub = np.asarray(loglike_sub, dtype=float).reshape(-1)[inner]
            diff = self._quadratic(self.d0, self.d1, self.d2, du[inner])
            out[inner] = w[inner] * (sub + diff) + (1.0 - w[inner]) * out[inner]
        return out

    def as_dict(self) -> dict:
        """JSON-friendly summary (size of the correction terms)."""
        return {
            "d0": float(self.d0),
            "d1_norm": float(np.linalg.norm(self.d1)),
            "d2_norm": float(np.linalg.norm(self.d2)),
        }


def negative_definite(h) -> np.ndarray:
    """``h`` symmetrised with its eigenvalues made ``-|lambda|`` (at least ``1e-12`` of the
    largest in magnitude)."""
    w, v = np.linalg.eigh(0.5 * (h + h.T))
    w = np.maximum(np.abs(w), 1e-12 * max(float(np.max(np.abs(w))), 1e-300))
    return -(v * w) @ v.T


def quadratic_correction(full, sub, u_hat, *, temper: float = 1.0, engine: str = "auto",
                         taper: bool = True) -> QuadraticCorrection:
    """Control variate for ``sub`` (subsample likelihood) against ``full`` around ``u_hat``.

    The difference ``l_full - l_sub`` is expanded in the box coordinates, where it is
    smooth even when a parameter sits near a bound (there ``z`` is ``log`` of the distance
    to the bound, and a quadratic in ``z`` would miss the difference by hundreds of nats a
    few units of ``z`` away).

    Parameters
    ----------
    full, sub : sgdstat.fit.likelihood.Likelihood
        Likelihoods of all samples and of the subsample (same model, kind and space).
    u_hat : array_like, shape (d,)
        Expansion point in box coordinates (the sampler uses the likelihood point of the
        mode of the density it samples).
    temper : float
        Power on the likelihood; the taper's metric is ``temper`` times the full data's
        curvature at ``u_hat``, so the taper radius is in standard deviations of the
        likelihood points the sampler visits.
    engine : str
        Derivative engine of :func:`loglike_derivatives`.
    taper : bool
        Blend into the full expansion far out (default); False: the corrected subsample
        everywhere.
    """
    u_hat = np.asarray(u_hat, dtype=float).reshape(-1)
    vf, gf, hf = loglike_derivatives(full, u_hat, engine, coords="box")
    vs, gs, hs = loglike_derivatives(sub, u_hat, engine, coords="box")
    l2 = negative_definite(hf)
    return QuadraticCorrection(
        u_hat=u_hat, d0=vf - vs, d1=gf - gs, d2=hf - hs, l0=vf, l1=gf, l2=l2,
        precision=-temper * l2 if taper else None,
    )
