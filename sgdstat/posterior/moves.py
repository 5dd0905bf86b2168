"""emcee moves of the posterior sampler, and the Laplace proposal they can use.

``"de"``: emcee's ``DEMove`` (probability 0.8) and ``DESnookerMove`` (0.2), ter Braak &
Vrugt (2008). ``"stretch"``: Goodman & Weare's stretch move, ``a = 2``. ``"laplace"``:
with probability :data:`LAPLACE_WEIGHT` an independence Metropolis-Hastings step whose
proposal is a multivariate Student-t with :data:`LAPLACE_DF` degrees of freedom centred
at the posterior mode with the Laplace covariance as its scale matrix
(:class:`LaplaceProposal`), otherwise a ``"de"`` step (the same 0.8 : 0.2 split).

Every move leaves the sampled density invariant, so a mixture of them does too; the
Laplace part only changes how fast the chain mixes. It proposes every walker at once
from the same fixed density, independently of the others, so one call of the log
density serves the whole ensemble. Where the posterior is close to its Laplace
approximation (the usual case with about a million samples per channel) most proposals
are accepted and the autocorrelation time is a few steps; the t tails decay slower than
a Gaussian's, which keeps the importance ratio bounded for Gaussian-tailed posteriors
(the condition for a uniformly ergodic independence sampler, Mengersen & Tweedie 1996).
Where the posterior is far from Gaussian the proposals are mostly rejected and the
differential-evolution steps carry the chain; at every chunk boundary of a run that goes
on, :func:`~sgdstat.posterior.sampler.run_ensemble` refits the proposal to the mean and
covariance of the second half of the chain so far (:meth:`LaplaceProposal.refit`).
"""

from __future__ import annotations

import numpy as np

from sgdstat.config import DEFAULTS

__all__ = [
    "MOVES",
    "DEFAULT_MOVES",
    "LAPLACE_DF",
    "LAPLACE_WEIGHT",
    "CORR_EIG_FLOOR",
    "laplace_root",
    "LaplaceProposal",
    "make_moves",
]

MOVES = ("laplace", "de", "stretch")
"""Names accepted by :func:`make_moves` (``SamplerConfig.moves``)."""

DEFAULT_MOVES = DEFAULTS["posterior"]["moves"]
"""Moves of the posterior sampler unless configured otherwise (the schema's)."""

LAPLACE_DF = 4.0
"""Degrees of freedom of the Laplace proposal's Student-t."""

LAPLACE_WEIGHT = 0.5
"""Probability of an independence step under ``"laplace"``."""

CORR_EIG_FLOOR = 1e-6
"""Floor of the Laplace correlation matrix's eigenvalues, relative to the largest."""


def laplace_root(cov) -> np.ndarray:
    """A square root ``R`` (``R R^T`` = the regularised ``cov``) of a Laplace covariance.

    ``cov`` is symmetrised and the eigenvalues of its correlation matrix are floored at
    :data:`CORR_EIG_FLOOR` of the largest, so that draws span every direction (a weakly
    identified channel gives a near-singular Laplace covariance).

    Parameters
    ----------
    cov : array[ndim, ndim]

    Returns
    -------
    array[ndim, ndim]
    """
    cov = np.asarray(cov, dtype=float)
    cov = 0.5 * (cov + cov.T)
    sd = np.sqrt(np.maximum(np.diag(cov), 1e-300))
    corr = cov / np.outer(sd, sd)
    evals, evecs = np.linalg.eigh(corr)
    evals = np.maximum(evals, CORR_EIG_FLOOR * np.max(evals))
    return sd[:, None] * (evecs * np.sqrt(evals))


class LaplaceProposal:
    """Independence proposal ``t_df(mean, R R^T)`` for :class:`emcee.moves.MHMove`.

    Parameters
    ----------
    mean : array[ndim]
        Posterior mode, unconstrained coordinates.
    cov : array[ndim, ndim]
        Laplace covariance there (regularised by :func:`laplace_root`).
    df : float, optional
        Degrees of freedom (default :data:`LAPLACE_DF`).

    Calling it with ``coords`` (``array[n, ndim]``) and emcee's ``random``
    (a ``numpy.random.RandomState``) returns the proposed ``array[n, ndim]`` and the
    Hastings terms ``log q(coords) - log q(proposed)``, ``array[n]``.
    """

    def __init__(self, mean, cov, df: float = LAPLACE_DF):
        self.df = float(df)
        self.recentre(mean, cov)

    def recentre(self, mean, cov) -> None:
        """Replace the centre and scale matrix (regularised by :func:`laplace_root`)."""
        self.mean = np.asarray(mean, dtype=float)
        self.root = laplace_root(cov)
        self.inv_root = np.linalg.inv(self.root)

    def refit(self, draws) -> None:
        """Recentre on the mean and covariance of ``draws`` (``array[n, ndim]``)."""
        draws = np.asarray(draws, dtype=float)
        self.recentre(draws.mean(axis=0), np.cov(draws, rowvar=False))

    def log_density(self, x) -> np.ndarray:
        """``log q(x)`` up to a constant, ``array[n]``."""
        w = (np.asarray(x, dtype=float) - self.mean) @ self.inv_root.T
        return -0.5 * (self.df + self.mean.size) * np.log1p(np.sum(w * w, axis=-1) / self.df)

    def __call__(self, coords, random):
        n, ndim = coords.shape
        z = random.standard_normal((n, ndim))
        scale = np.sqrt(self.df / random.chisquare(self.df, n))
        proposed = self.mean + (z @ self.root.T) * scale[:, None]
        return proposed, self.log_density(coords) - self.log_density(proposed)


def make_moves(name: str, laplace: LaplaceProposal | None = None):
    """emcee ``moves`` argument for ``name`` (one of :data:`MOVES`).

    Raises
    ------
    ValueError
        For an unknown name, or ``"laplace"`` without a proposal.
    """
    import emcee

    de = [(emcee.moves.DEMove(), 0.8), (emcee.moves.DESnookerMove(), 0.2)]
    if name == "de":
        return de
    if name == "stretch":
        return emcee.moves.StretchMove(a=2.0)
    if name == "laplace":
        if laplace is None:
            raise ValueError("moves 'laplace' need the Laplace proposal (mode and covariance)")
        rest = 1.0 - LAPLACE_WEIGHT
        return [(emcee.moves.MHMove(laplace), LAPLACE_WEIGHT)] + [(m, rest * w) for m, w in de]
    raise ValueError(f"unknown moves {name!r}; expected one of {', '.join(MOVES)}")
