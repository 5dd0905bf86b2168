"""Maximum-likelihood fitting: likelihoods, parameter transforms, IPOPT fits, Laplace.

Modules: :mod:`~sgdstat.fit.transforms` (:class:`ParameterSpace`),
:mod:`~sgdstat.fit.likelihood` (:class:`Likelihood`), :mod:`~sgdstat.fit.mle`
(:func:`fit_channel`, :class:`FitResult`), :mod:`~sgdstat.fit.laplace`. The likelihood is
documented in ``docs/likelihood.md``.
"""

from sgdstat.fit.laplace import LaplaceApproximation, laplace_approximation
from sgdstat.fit.likelihood import KINDS, FitDataError, Likelihood
from sgdstat.fit.mle import FitConvergenceWarning, FitResult, fit_channel, objective_at
from sgdstat.fit.transforms import ParameterSpace, default_bounds, parameter_space

__all__ = [
    "KINDS",
    "FitDataError",
    "FitConvergenceWarning",
    "FitResult",
    "LaplaceApproximation",
    "Likelihood",
    "ParameterSpace",
    "fit_channel",
    "laplace_approximation",
    "objective_at",
    "default_bounds",
    "parameter_space",
]
