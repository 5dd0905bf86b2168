"""Is the chain on the density it names? The full-data check run after every posterior.

The sampler evaluates a cheap density ``q`` (the likelihood of a subsample, corrected by
a control variate) at every step, but names the exact one ``p``: the same prior, the
same adjustment, the likelihood of every sample. Convergence diagnostics (R-hat, ESS)
only say that the chain mixed on ``q``. :func:`check_exactness` evaluates ``p`` at
``ndraws`` kept draws spread over the chain and compares, for each draw,

    delta = log p(z) - log q(z)

(up to a constant, which cancels in the posterior): ``sd`` and ``max_dev`` (largest
``|delta - median delta|``) in nats, and the importance-sampling effective sample size
fraction of the weights ``exp(delta)`` (Kish). The chain is accepted as a sample of ``p``
when ``sd <= sd_max`` (default 0.2 nats: weights within about 20%, an ESS fraction above
0.96) and ``max_dev <= dev_max`` (2 nats).

A second, independent question is whether the draws are centred on the data. The
adjusted (tempered) full-data log-likelihood at the maximum-likelihood point, minus its
value at each draw, is the *gap*; with the sandwich adjustment the likelihood is
maximal at the fit, so every gap is ``>= 0`` up to rounding, and for a Gaussian posterior
of ``d`` parameters ``2 gap ~ chi2_d``. ``ml_gap`` (the smallest gap: does the fit beat
every draw, and by how little) and ``gap_median`` against ``gap_expected`` (the median
of ``chi2_d / 2``) are reported; a posterior centred away from the data shows gaps of
hundreds of nats (the failure this check was built to catch), and one with
``gap_median`` above the 0.999 quantile of ``chi2_d / 2`` fails.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

__all__ = ["SD_MAX", "DEV_MAX", "Exactness", "check_exactness", "spread_draws"]

SD_MAX = 0.2
"""Largest accepted sd of ``log p - log q`` over the checked draws, nats."""

DEV_MAX = 2.0
"""Largest accepted ``|delta - median delta|`` of one draw, nats."""


@dataclass(frozen=True)
class Exactness:
    """Result of :func:`check_exactness` (module docstring).

    Attributes
    ----------
    ndraws : int
    sd, max_dev : float
        Of ``delta = log p - log q`` over the draws, nats.
    ess_fraction : float
        Kish effective sample size of ``exp(delta)``, divided by ``ndraws``.
    ml_gap : float
        Exact log-likelihood part at the maximum-likelihood point minus the largest over
        the draws (nats; ``>= 0`` when the fit beats every draw).
    gap_median : float
        Median over the draws of that difference.
    gap_expected : float
        Median of ``chi2_d / 2``, what ``gap_median`` is for a Gaussian posterior.
    passed : bool
    reason : str
        ``"exact"`` or which bound failed, with values.
    """

    ndraws: int
    sd: float
    max_dev: float
    ess_fraction: float
    ml_gap: float
    gap_median: float
    gap_expected: float
    passed: bool
    reason: str

    def as_dict(self) -> dict:
        """JSON-friendly dictionary."""
        return {k: (v if isinstance(v, (bool, str)) else float(v)) for k, v in asdict(self).items()}


def spread_draws(flat, ndraws: int) -> np.ndarray:
    """Indices of ``ndraws`` kept draws evenly spread over ``flat`` (all when fewer)."""
    n = len(flat)
    if n <= ndraws:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, ndraws).round().astype(int))


def check_exactness(exact, z, sampled_log_prob, z_ml, *, sd_max: float = SD_MAX,
                    dev_max: float = DEV_MAX) -> Exactness:
    """Compare the sampler's log density at draws with the exact one.

    Parameters
    ----------
    exact : sgdstat.posterior.density.LogPosterior
        The density the posterior names (full-data likelihood, no control variate).
    z : array[m, ndim]
        Draws (the sampler's coordinates).
    sampled_log_prob : array[m]
        The sampler's log density at ``z`` (the chain's stored ``log_prob``).
    z_ml : array[ndim]
        Maximum-likelihood point in the same coordinates (inside the prior support).
    sd_max, dev_max : float
        Acceptance bounds, nats.

    Returns
    -------
    Exactness
    """
    from scipy.stats import chi2

    z = np.atleast_2d(np.asarray(z, dtype=float))
    base, ll = exact.parts(np.vstack([z, np.asarray(z_ml, float)[None, :]]))
    ll = exact.temper * ll
    log_p = base[:-1] + ll[:-1]
    delta = log_p - np.asarray(sampled_log_prob, dtype=float).reshape(-1)
    finite = np.isfinite(delta)
    if not finite.all():
        return Exactness(len(z), np.inf, np.inf, 0.0, np.nan, np.nan, np.nan, False,
                         f"exact density not finite at {int((~finite).sum())} of {len(z)} draws")
    centred = delta - np.median(delta)
    w = np.exp(centred - centred.max())
    ess = float(w.sum() ** 2 / np.sum(w**2) / len(w))
    gaps = ll[-1] - ll[:-1]
    d = z.shape[1]
    gap_expected = float(chi2.median(d) / 2)
    sd, dev = float(np.std(delta)), float(np.max(np.abs(centred)))
    failures = []
    if sd > sd_max:
        failures.append(f"sd of log p - log q {sd:.3g} nats (needs <= {sd_max:g})")
    if dev > dev_max:
        failures.append(f"largest deviation {dev:.3g} nats (needs <= {dev_max:g})")
    gap_median = float(np.median(gaps))
    if gap_median > chi2.ppf(0.999, d) / 2:
        failures.append(f"median likelihood gap to the fit {gap_median:.3g} nats "
                        f"(a Gaussian posterior gives {gap_expected:.2f})")
    return Exactness(
        ndraws=len(z), sd=sd, max_dev=dev, ess_fraction=ess, ml_gap=float(np.min(gaps)),
        gap_median=gap_median, gap_expected=gap_expected, passed=not failures,
        reason="; ".join(failures) or "exact",
    )
