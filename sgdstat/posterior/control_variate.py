"""Second-order control variate that makes a subsample log-likelihood track the full one.

The sampler evaluates the likelihood on a stratified subsample for speed. Used alone,
the subsample moves the posterior mode by about ``sqrt(n_eff / n_sub)`` posterior
standard deviations, which is far outside the intervals when the data are nearly
independent (``n_eff`` close to ``n``). Following the difference estimator of Quiroz,
Kohn, Villani & Tran (JASA 2019) and Bardenet, Doucet & Holmes (JMLR 2017), we add the
second-order Taylor expansion of ``l_full - l_sub`` around the mode ``z_hat`` of the
sampled density (:mod:`sgdstat.posterior.mode`), computed once with exact derivatives
and taken in the box coordinates ``y`` (``log x`` for the scale parameters, ``x`` for the
others) of the point:

    l_cv(z) = l_sub(z) + D0 + D1 . dy + dy^T D2 dy / 2,   dy = y(z) - y(z_hat),

with ``D0, D1, D2`` the value, gradient and Hessian of ``l_full - l_sub`` at ``y(z_hat)``.
``l_cv`` equals ``l_full`` to second order: its error is the third-order remainder of the
difference, negligible at the scale of a concentrated posterior, so the posterior is
centred on the full-data likelihood while each step costs only the subsample. The
expansion is in ``y`` rather than in the sampler's ``z`` because the difference is smooth
in the natural parameters: near a bound ``z`` is the logarithm of the distance to it, the
posterior bulk spans orders of magnitude of that distance: on the MERL grid
(silver-paint green, ``F0`` near 0, 4,000 of 923,688 samples) the quadratic in ``z``
misses the difference by 640 nats 2.5 units of ``z_F0`` from the mode, the one in ``y``
by 0.05.

The expansion is only valid near ``z_hat``. Far away neither an unbounded quadratic nor
the raw subsample can be trusted: the raw subsample likelihood is biased by about
``sqrt(n / n_sub)`` posterior standard deviations, which at full MERL resolution
(n = 923,688, n_sub = 4,000) makes it thousands of nats higher in places outside the
bulk, so a correction that simply switched off there gave the walkers a spurious mode
(measured: silver-paint green, 2,300 nats above the true mode, 16 standard deviations
out along ``z_F0``). The corrected likelihood is therefore blended, by a smooth weight of
the posterior Mahalanobis radius ``r = sqrt(dz^T C^-1 dz)`` (``C`` the covariance of the
tempered posterior in ``z``), into the full data's own second-order expansion
``q(y) = L0 + L1 . dy + dy^T L2 dy / 2`` at the same point (``L2`` made negative
definite), which falls off in every direction: weight 1 for ``r <= r_inner`` (default 8,
far outside the posterior bulk of a 7-parameter model, whose ``r`` rarely exceeds 5),
falling smoothly (``cos^2``) to 0 at ``r_outer`` (default 16).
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


def loglike_derivative_fn(likelihood, engine: str = "auto", *, coords: str = "z"):
    """``z -> (value, gradient (d,), Hessian (d, d))`` of ``loglike(natural(z))`` (exact AD).

    Built once per likelihood, so repeated calls (a Newton search) pay only the
    evaluation. The derivatives are taken in the unconstrained coordinates ``z``
    (``coords="z"``) or in the box coordinates ``y`` of ``natural(z)`` (``coords="box"``:
    ``log x`` for the scale parameters, ``x`` for the others). ``engine`` as for the fit
    (:data:`sgdstat.fit.mle.ENGINES`): the compiled objective's value, gradient and
    Hessian in box coordinates, turned into ``-loglike``'s
    (:func:`~sgdstat.fit.laplace.nll_box_derivatives`) and for ``z`` chained
    (:func:`~sgdstat.fit.laplace.derivatives_box_to_z`); or CasADi AD of the symbolic
    log-likelihood (``"symbolic"``, or ``"auto"`` without a compiler).
    """
    from sgdstat.fit.laplace import derivatives_box_to_z, nll_box_derivatives
    from sgdstat.fit.likelihood import loglike_from_objective
    from sgdstat.fit.mle import _compiled_objective

    if coords not in ("z", "box"):
        raise ValueError(f"coords must be 'z' or 'box', got {coords!r}")
    space = likelihood.space
    compiled = _compiled_objective(likelihood, engine)
    if compiled is not None:
        k = len(space.model_names) if likelihood.kind != "student_t_cbrt" else None

        def derivatives(z):
            nat = {n: float(np.asarray(v).reshape(-1)[0])
                   for n, v in space.to_natural(np.asarray(z, float)).items()}
            objective, g, h = compiled.evaluate(space.to_box(nat))
            # the Gaussian objectives do not involve sigma: keep the model rows only
            grad, hess = nll_box_derivatives(likelihood, nat, g[:k], h[:k, :k],
                                             objective=objective)
            if coords == "z":
                grad, hess = derivatives_box_to_z(space, z, grad, hess)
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

    def symbolic(z):
        z = np.asarray(z, dtype=float)
        x = z if coords == "z" else space.to_box(space.to_natural(z))
        value, g, h = f(x)
        h = np.asarray(h, dtype=float)
        return float(value), np.asarray(g, dtype=float).ravel(), 0.5 * (h + h.T)

    return symbolic


def loglike_derivatives(likelihood, z, engine: str = "auto", *, coords: str = "z"
                        ) -> tuple[float, np.ndarray, np.ndarray]:
    """Value, gradient (d,) and Hessian (d, d) of ``loglike`` at one ``z``
    (:func:`loglike_derivative_fn`)."""
    return loglike_derivative_fn(likelihood, engine, coords=coords)(z)


@dataclass(frozen=True)
class QuadraticCorrection:
    """Corrected subsample log-likelihood (module docstring).

    ``l_cv(z) = w (l_sub + D0 + D1.dy + dy^T D2 dy / 2) + (1 - w) q(dy)`` with
    ``dy = y(z) - y(z_hat)``, ``y`` the box coordinates of ``natural(z)``, ``w`` the taper
    and ``q(dy) = L0 + L1.dy + dy^T L2 dy / 2`` the full data's expansion.

    Attributes
    ----------
    space : ParameterSpace
        Maps ``z`` to ``y``.
    z_hat : ndarray, shape (d,)
        Expansion point in ``z``.
    d0 : float
    d1 : ndarray, shape (d,)
    d2 : ndarray, shape (d, d)
        Value, gradient and Hessian of ``l_full - l_sub`` at ``y(z_hat)``, in ``y``.
    l0 : float
    l1 : ndarray, shape (d,)
    l2 : ndarray, shape (d, d)
        Those of ``l_full``, ``l2`` with its eigenvalues made negative (``-|lambda|``,
        at least ``1e-12`` of the largest).
    precision : ndarray, shape (d, d), optional
        Inverse posterior covariance in ``z`` (the taper's metric); None: no taper.
    """

    space: object
    z_hat: np.ndarray
    d0: float
    d1: np.ndarray
    d2: np.ndarray
    l0: float
    l1: np.ndarray
    l2: np.ndarray
    precision: np.ndarray | None = None
    r_inner: float = 8.0
    r_outer: float = 16.0

    def __post_init__(self):
        y_hat = self.space.to_box(self.space.to_natural(self.z_hat[None, :]))
        object.__setattr__(self, "_y_hat", y_hat)

    def offsets(self, z) -> np.ndarray:
        """``dy = y(z) - y(z_hat)``, shape (n, d)."""
        return self.space.to_box(self.space.to_natural(np.atleast_2d(z))) - self._y_hat

    def taper(self, dz) -> np.ndarray:
        """Weight in [0, 1] of the corrected subsample at offsets ``dz = z - z_hat`` (n, d)."""
        if self.precision is None:
            return np.ones(dz.shape[0])
        r = np.sqrt(np.maximum(np.sum((dz @ self.precision) * dz, axis=1), 0.0))
        t = np.clip((r - self.r_inner) / (self.r_outer - self.r_inner), 0.0, 1.0)
        return np.where(t < 1.0, np.cos(0.5 * np.pi * t) ** 2, 0.0)  # exactly 0 outside

    @staticmethod
    def _quadratic(c0, c1, c2, dy):
        return c0 + dy @ c1 + 0.5 * np.sum((dy @ c2) * dy, axis=1)

    def full_expansion(self, z) -> np.ndarray:
        """``q``: the full data's expansion at ``z`` (n, d), shape (n,)."""
        return self._quadratic(self.l0, self.l1, self.l2, self.offsets(z))

    def __call__(self, z, loglike_sub) -> np.ndarray:
        """``l_cv`` at ``z`` (n, d) from the subsample log-likelihood there, shape (n,)."""
        z = np.atleast_2d(np.asarray(z, dtype=float))
        w = self.taper(z - self.z_hat)
        dy = self.offsets(z)
        out = self._quadratic(self.l0, self.l1, self.l2, dy)
        inner = w > 0  # beyond r_outer the subsample value is not used (it may be -inf)
        if np.any(inner):
            sub = np.asarray(loglike_sub, dtype=float).reshape(-1)[inner]
            diff = self._quadratic(self.d0, self.d1, self.d2, dy[inner])
            out[inner] = w[inner] * (sub + diff) + (1.0 - w[inner]) * out[inner]
        return out

    def as_dict(self) -> dict:
        """JSON-friendly summary (size of the correction terms)."""
        return {
            "d0": float(self.d0),
            "d1_norm": float(np.linalg.norm(self.d1)),
            "d2_norm": float(np.linalg.norm(self.d2)),
        }


def _negative_definite(h) -> np.ndarray:
    w, v = np.linalg.eigh(0.5 * (h + h.T))
    w = np.maximum(np.abs(w), 1e-12 * max(float(np.max(np.abs(w))), 1e-300))
    return -(v * w) @ v.T


def quadratic_correction(full, sub, z_hat, cov=None, *, engine: str = "auto"
                         ) -> QuadraticCorrection:
    """Control variate for ``sub`` (subsample likelihood) against ``full`` around ``z_hat``.

    The difference ``l_full - l_sub`` is expanded in the box coordinates, where it is
    smooth over the posterior bulk even when a parameter sits near a bound (there ``z``
    is ``log`` of the distance to the bound, and a quadratic in ``z`` would miss the
    difference by hundreds of nats a few units of ``z`` away).

    Parameters
    ----------
    full, sub : sgdstat.fit.likelihood.Likelihood
        Likelihoods of all samples and of the subsample (same model, kind and space).
    z_hat : array_like, shape (d,)
        Expansion point in unconstrained coordinates (the sampler uses the mode of the
        density it samples, :func:`sgdstat.posterior.mode.posterior_mode`).
    cov : array_like, shape (d, d), optional
        Covariance of the posterior around ``z_hat`` in ``z``, which sets the taper
        radius; None: no taper (the corrected subsample everywhere).
    engine : str
        Derivative engine of :func:`loglike_derivatives`.
    """
    z_hat = np.asarray(z_hat, dtype=float)
    vf, gf, hf = loglike_derivatives(full, z_hat, engine, coords="box")
    vs, gs, hs = loglike_derivatives(sub, z_hat, engine, coords="box")
    precision = None
    if cov is not None:
        w, v = np.linalg.eigh(0.5 * (np.asarray(cov, float) + np.asarray(cov, float).T))
        w = np.maximum(w, 1e-12 * max(float(w.max()), 1e-300))
        precision = (v / w) @ v.T
    return QuadraticCorrection(
        space=full.space, z_hat=z_hat, d0=vf - vs, d1=gf - gs, d2=hf - hs, l0=vf, l1=gf,
        l2=_negative_definite(hf), precision=precision,
    )
