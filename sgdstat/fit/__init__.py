"""Maximum-likelihood fitting: likelihoods, parameter transforms, IPOPT fits, Laplace.

Modules: :mod:`~sgdstat.fit.transforms` (:class:`ParameterSpace`),
:mod:`~sgdstat.fit.likelihood` (:class:`Likelihood`), :mod:`~sgdstat.fit.mle`
(:func:`fit_channel`, :class:`FitResult`), :mod:`~sgdstat.fit.laplace`. The likelihood is
documented in ``docs/likelihood.md``.

The names below are imported on first access, so importing one submodule (the C
emitter :mod:`~sgdstat.fit.simd`, say) does not import IPOPT's fitting stack.
"""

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

_LAZY = {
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
}


def __getattr__(name):
    """Import the re-exported names from their submodules on first access."""
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f"sgdstat.fit.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'sgdstat.fit' has no attribute {name!r}")
