"""The sampled log density, in box coordinates of the parameters the fit leaves free.

The sampler's coordinates ``x`` (:class:`Coordinates`) are the box coordinates of
:class:`~sgdstat.fit.transforms.ParameterSpace` (``log x`` for the scale parameters
``alpha, m, sigma, nu``, ``x`` itself for the others) of the parameters that are not
pinned. For one channel (``array[n, ndim]`` of walkers ``x``, ``theta`` their natural
values):

    log p(x) = log prior(theta) + log |d theta / d x| + temper * l(u),
    u = project(y(adjust(x)))   (the likelihood point; ``adjust(x) = x_hat + C (x - x_hat)``
                                 with the sandwich adjustment of :mod:`sgdstat.posterior.scale`,
                                 ``x`` itself without one),

with ``l`` the log-likelihood at the natural values of ``u`` and ``-inf`` outside the
prior's support. Bounds are part of the density, not of the coordinates, so a posterior
against a bound is a truncated density in ``x`` (in the fit's unconstrained coordinates,
``F0 = exp(z)``, it would have an exponential tail towards the bound, which an ensemble
sampler crosses slowly).

**Parameters on a bound are pinned.** Where the maximum-likelihood fit ends on a bound
or on ``F0 - F1 = c`` (about one channel in three of the published table: ``F0 = 0``,
``F0 - F1 = 1``, ``p = 0``, ``rho_s = 0``), the likelihood still rises beyond it, and the
constrained estimator stays on the bound. A Gaussian posterior of the sandwich's width
truncated there puts its mass well inside, and the parameters correlated with the pinned
one shift to compensate (chrome red, ``F0 = 0`` and ``F0 - F1 = 1``; measured:
``docs/results.md``, "Posterior"). So the posterior is taken on the face of the active
constraints: those parameters keep their fitted values (``F1 = F0 - c`` follows ``F0``
when only the Fresnel constraint is active), reported as pinned.

``u`` is projected onto the feasible set (box and Fresnel constraint,
:meth:`ParameterSpace.project`): the contraction towards a fit can leave it at the iid
posterior's scale, and outside it the likelihood may rise above the fit's (on chrome red
before pinning by hundreds of nats: ``docs/results.md``, "Posterior"). ``l`` is either
the full-data likelihood (the exact density) or a subsample likelihood corrected by a
control variate (:mod:`sgdstat.posterior.control_variate`; what the sampler evaluates at
every step).
:class:`LogPosterior` is vectorised: emcee (``vectorize=True``) hands over a whole
half-ensemble, and the likelihood is called once on the walkers inside the prior support.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

__all__ = ["batched_loglike", "pinned_parameters", "Coordinates", "LogPosterior"]


def batched_loglike(likelihood, engine: str = "auto") -> Callable:
    """``natural (dict of array[m, 1]) -> array[m]``: the log-likelihood of ``likelihood``
    over many parameter points: ``"compiled"``, :class:`sgdstat.fit.batch_kernel.BatchLoglike`
    (one C loop vectorised over the walkers), or ``"symbolic"``, ``Likelihood.loglike``
    batched over walkers in NumPy (:data:`sgdstat.fit.cbuild.ENGINES`); both agree to
    rounding."""
    from sgdstat.fit.cbuild import check_engine, compiled_or_none

    if check_engine(engine, "posterior") == "symbolic":
        return likelihood.loglike
    from sgdstat.fit.batch_kernel import BatchLoglike

    compiled = compiled_or_none(lambda: BatchLoglike(likelihood), engine,
                                "the sampler uses the NumPy log-likelihood (slower)")
    return likelihood.loglike if compiled is None else compiled


def pinned_parameters(active) -> dict:
    """How the constraints a fit lies on pin parameters in the sampler's coordinates.

    Parameters
    ----------
    active : iterable of str
        :meth:`~sgdstat.fit.transforms.ParameterSpace.active` names.

    Returns
    -------
    dict of str to str
        ``name -> "fixed"`` for a parameter on a bound of its own, ``"F1" -> "tied"`` when
        ``F0 - F1 = c`` holds (``F1 = F0 - c`` moves with ``F0``; fixed when ``F0`` is).
    """
    out = {}
    for a in active:
        if a == "F0-F1<=c":
            out.setdefault("F1", "tied")
        else:
            out[a.split(">=")[0].split("<=")[0]] = "fixed"
    if out.get("F1") == "tied" and out.get("F0") == "fixed":
        out["F1"] = "fixed"
    return out


class Coordinates:
    """The sampler's coordinates ``x``: box coordinates of the parameters not pinned.

    A parameter the maximum-likelihood fit leaves on a bound is held there (module
    docstring): ``y(x) = y_hat + N (x - x_hat)``, with ``N`` the identity on the free
    coordinates, ``F1`` following ``F0`` when ``F0 - F1 = c`` is active, and the pinned
    coordinates at their fitted values.

    Parameters
    ----------
    space : ParameterSpace
    y_hat : array[d], optional
        Box coordinates of the fit (required when ``active`` pins anything).
    active : iterable of str
        Constraints the fit lies on.
    """

    def __init__(self, space, y_hat=None, active=()):
        self.space = space
        self.pinned = pinned_parameters(active)
        if self.pinned and y_hat is None:
            raise ValueError("pinned parameters need the fit's box coordinates y_hat")
        d = space.ndim
        self.y_hat = np.zeros(d) if y_hat is None else np.asarray(y_hat, float).reshape(-1)
        self.free = np.array([j for j, n in enumerate(space.names) if n not in self.pinned],
                             dtype=int)
        self.names = tuple(space.names[j] for j in self.free)
        self.ndim = len(self.names)
        basis = np.zeros((d, self.ndim))
        basis[self.free, np.arange(self.ndim)] = 1.0
        if self.pinned.get("F1") == "tied":
            basis[space.names.index("F1"), self.names.index("F0")] = 1.0
        self.basis = basis
        self.x_hat = self.y_hat[self.free]
        self._log = np.array([n in space.log_scale for n in self.names], dtype=bool)

    def to_box(self, x) -> np.ndarray:
        """``array[..., ndim] -> array[..., d]`` box coordinates of all parameters."""
        return self.y_hat + (np.asarray(x, dtype=float) - self.x_hat) @ self.basis.T

    def to_natural(self, x) -> dict:
        """``array[..., ndim] -> {name: array[...]}`` for every parameter of the space."""
        return self.space.box_to_natural(self.to_box(x))

    def from_natural(self, natural) -> np.ndarray:
        """``{name: array[...]} -> array[..., ndim]`` (the free coordinates)."""
        return np.asarray(self.space.to_box(natural), dtype=float)[..., self.free]

    def log_jacobian(self, x) -> np.ndarray:
        """``log |det d theta_free / d x|`` (the sum of the log-scale coordinates)."""
        return np.sum(np.asarray(x, dtype=float)[..., self._log], axis=-1)


class LogPosterior:
    """Vectorised log density of the sampler (module docstring).

    Parameters
    ----------
    loglike : callable or None
        ``loglike(natural) -> array[m]`` with ``natural`` mapping each name to
        ``array[m, 1]`` (:func:`batched_loglike`). None: only the prior and Jacobian part
        is available (:meth:`prior_and_jacobian`).
    coords : Coordinates or ParameterSpace
        The sampler's coordinates (a space: all of its parameters, none pinned).
    prior : Prior
        ``log_prob(natural) -> array[n]`` (``-inf`` outside its support).
    temper : float
        Power on the likelihood, in (0, 1].
    adjustment : callable, optional
        ``adjust(x array[m, ndim]) -> array[m, ndim]`` in the sampler's coordinates
        (:class:`sgdstat.posterior.scale.LinearAdjustment`).
    control_variate : callable, optional
        ``cv(u array[m, d], loglike_sub array[m]) -> array[m]``: the subsample
        log-likelihood at ``u`` corrected to the full data's
        (:class:`~sgdstat.posterior.control_variate.QuadraticCorrection`).
    """

    def __init__(self, loglike: Callable | None, coords, prior, *, temper: float = 1.0,
                 adjustment: Callable | None = None, control_variate: Callable | None = None):
        if not 0 < temper <= 1:
            raise ValueError(f"temper must be in (0, 1], got {temper}")
        self.loglike = loglike
        self.coords = coords if isinstance(coords, Coordinates) else Coordinates(coords)
        self.space = self.coords.space
        self.prior = prior
        self.temper = float(temper)
        self.adjustment = adjustment
        self.control_variate = control_variate

    @property
    def names(self) -> tuple:
        """Names of the sampler's coordinates, in order."""
        return self.coords.names

    def prior_and_jacobian(self, x):
        """``log prior(theta(x)) + log |det d theta / d x|`` (``-inf`` outside the support)
        and ``theta``, for ``x`` of shape ``array[n, ndim]``."""
        natural = {k: np.asarray(v, dtype=float) for k, v in self.coords.to_natural(x).items()}
        with np.errstate(invalid="ignore"):
            base = np.asarray(self.prior.log_prob(natural), dtype=float) \
                + self.coords.log_jacobian(x)
        return base, natural

    def likelihood_point(self, x) -> np.ndarray:
        """Box coordinates ``u`` (all parameters) where the likelihood is evaluated for
        walkers ``x``, ``array[m, d]``."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        if self.adjustment is None:
            return self.coords.to_box(x)
        u = self.space.box_to_natural(self.coords.to_box(self.adjustment(x)))
        return np.asarray(self.space.to_box(self.space.project(u)), dtype=float)

    def loglike_at(self, u) -> np.ndarray:
        """Log-likelihood (control variate applied, not tempered) at box points ``u``."""
        nat = self.space.box_to_natural(u)
        ll = np.asarray(self.loglike({k: np.asarray(v)[:, None] for k, v in nat.items()}),
                        dtype=float).reshape(-1)
        if self.control_variate is not None:
            ll = np.asarray(self.control_variate(u, ll), dtype=float).reshape(-1)
        return ll

    def parts(self, y):
        """Prior-and-Jacobian part and the untempered log-likelihood of each walker.

        Parameters
        ----------
        y : array[n, ndim]
            Walkers in the sampler's coordinates.

        Returns
        -------
        base, loglike : array[n], array[n]
            ``loglike`` is ``-inf`` where ``base`` is (the likelihood is not evaluated
            outside the prior support).
        """
        y = np.atleast_2d(np.asarray(y, dtype=float))
        base, _ = self.prior_and_jacobian(y)
        ll = np.full(y.shape[0], -np.inf)
        ok = np.isfinite(base)
        if np.any(ok):
            ll[ok] = self.loglike_at(self.likelihood_point(y[ok]))
        return base, ll

    def __call__(self, y):
        """Log density of each walker, ``array[n, ndim] -> array[n]``; ``-inf`` outside the
        prior support or where the likelihood is not finite (floating-point overflow far
        out in the tails, where proposals land, is not warned about)."""
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            base, ll = self.parts(y)
            out = base + self.temper * ll
        out[~np.isfinite(out)] = -np.inf
        return out
