"""Bayesian posterior of the BRDF and noise parameters: priors, emcee sampling, diagnostics.

Submodules: :mod:`~sgdstat.posterior.priors` (explicit configurable priors),
:mod:`~sgdstat.posterior.sampler` (vectorised log posterior in unconstrained
coordinates, chunked emcee runs with HDF5 resume), :mod:`~sgdstat.posterior.diagnostics`
(emcee autocorrelation times, ArviZ split R-hat and bulk/tail ESS),
:mod:`~sgdstat.posterior.mode` (the sampler's start: mode of the sampled density),
:mod:`~sgdstat.posterior.control_variate` (subsample likelihood corrected to all samples),
:mod:`~sgdstat.posterior.summary` (tables, InferenceData), :mod:`~sgdstat.posterior.scale`
(the honest scale: the sandwich adjustment or the temper of the likelihood) and
:mod:`~sgdstat.posterior.sbc` (simulation-based calibration) with its BRDF replication
(:mod:`~sgdstat.posterior.sbc_brdf`). See ``docs/posterior.md``.

The names below are imported on first access, so reading a posterior
(:mod:`~sgdstat.posterior.summary`) does not import emcee and SciPy's statistics.
"""

from sgdstat._lazy import lazy_exports

__all__ = [
    "ConvergenceCriteria",
    "Diagnostics",
    "diagnose",
    "default_priors",
    "Prior",
    "EnsembleResult",
    "LogPosterior",
    "SamplerConfig",
    "laplace_walkers",
    "run_ensemble",
    "PosteriorResult",
    "sample_posterior",
    "settings_from_config",
    "PosteriorMode",
    "posterior_mode",
    "HonestScale",
    "honest_scale",
    "add_derived",
    "natural_draws",
    "posterior_table",
    "to_inference_data",
]

__getattr__ = lazy_exports(__name__, {
    "LogPosterior": "density",
    "ConvergenceCriteria": "diagnostics",
    "Diagnostics": "diagnostics",
    "diagnose": "diagnostics",
    "EnsembleResult": "ensemble",
    "SamplerConfig": "ensemble",
    "laplace_walkers": "ensemble",
    "run_ensemble": "ensemble",
    "PosteriorMode": "mode",
    "posterior_mode": "mode",
    "Prior": "priors",
    "default_priors": "priors",
    "PosteriorResult": "sampler",
    "sample_posterior": "sampler",
    "settings_from_config": "sampler",
    "HonestScale": "scale",
    "honest_scale": "scale",
    "add_derived": "summary",
    "natural_draws": "summary",
    "posterior_table": "summary",
    "to_inference_data": "summary",
})
