"""Bayesian posterior of the BRDF and noise parameters: priors, emcee sampling, diagnostics.

Submodules: :mod:`~sgdstat.posterior.priors` (explicit configurable priors),
:mod:`~sgdstat.posterior.sampler` (vectorised log posterior in unconstrained
coordinates, chunked emcee runs with HDF5 resume), :mod:`~sgdstat.posterior.diagnostics`
(emcee autocorrelation times, ArviZ split R-hat and bulk/tail ESS),
:mod:`~sgdstat.posterior.mode` (the sampler's start: mode of the sampled density),
:mod:`~sgdstat.posterior.control_variate` (subsample likelihood corrected to all samples),
:mod:`~sgdstat.posterior.summary` (tables, InferenceData), :mod:`~sgdstat.posterior.scale`
(the honest scale: the sandwich adjustment or the temper of the likelihood) and
:mod:`~sgdstat.posterior.sbc` (simulation-based calibration). See ``docs/posterior.md``.
"""

from sgdstat.posterior.density import LogPosterior
from sgdstat.posterior.diagnostics import ConvergenceCriteria, Diagnostics, diagnose
from sgdstat.posterior.ensemble import EnsembleResult, SamplerConfig, laplace_walkers, run_ensemble
from sgdstat.posterior.mode import PosteriorMode, posterior_mode
from sgdstat.posterior.priors import Prior, default_priors
from sgdstat.posterior.sampler import PosteriorResult, sample_posterior, settings_from_config
from sgdstat.posterior.scale import HonestScale, honest_scale
from sgdstat.posterior.summary import add_derived, natural_draws, posterior_table, to_inference_data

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
