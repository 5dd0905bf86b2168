"""Maximum-likelihood fitting: likelihoods, parameter transforms, IPOPT fits, Laplace.

Modules: :mod:`~sgdstat.fit.transforms` (:class:`ParameterSpace`),
:mod:`~sgdstat.fit.likelihood` (:class:`Likelihood`), :mod:`~sgdstat.fit.mle`
(:func:`fit_channel`, :class:`FitResult`), :mod:`~sgdstat.fit.laplace`. The likelihood is
documented in ``docs/likelihood.md``.

The names below are imported on first access, so importing one submodule (the C
emitter :mod:`~sgdstat.fit.simd`, say) does not import IPOPT's fitting stack.
"""

from sgdstat._lazy import lazy_exports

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

__getattr__ = lazy_exports(__name__, {
    "KINDS": "likelihood",
    "default_bounds": "transforms",
    "FitDataError": "likelihood",
    "FitConvergenceWarning": "mle",
    "FitResult": "mle",
    "LaplaceApproximation": "laplace",
    "Likelihood": "likelihood",
    "ParameterSpace": "transforms",
    "fit_channel": "mle",
    "laplace_approximation": "laplace",
    "objective_at": "mle",
    "parameter_space": "transforms",
})
