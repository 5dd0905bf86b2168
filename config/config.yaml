# sgdstat workflow configuration. Validated against workflow/schemas/config.schema.yaml (a
# link to sgdstat/config.schema.yaml, the one home of every default: the library and the
# command line read theirs from it); every key has a default there, so a user config only
# needs the keys it changes. This file lists them all, with the schema's values.

# Where measurements come from.
#   synthetic: generate MERL-format files from the published SGD table (embedded default;
#              needs no download). One file per material, see `synthetic` below.
#   merl:      read <merl_dir>/<material>.binary (real MERL files, or any MERL-format file).
source: synthetic

# Folder of MERL .binary files, used when source is "merl".
merl_dir: ""

# Materials to process: a list of names (file stems), or "all" for every .binary file in
# merl_dir (source: merl) or all 100 published materials (source: synthetic).
# The default spans metal, plastic, paint and fabric.
materials:
  - brass
  - aluminium
  - green-plastic
  - blue-metallic-paint
  - dark-red-paint
  - red-fabric

# Synthetic data (source: synthetic): the published SGD parameters of each material, on a
# MERL grid, with known noise.
synthetic:
  model: sgd              # model that generates the data: sgd, beckmann or ggx
  grid: [45, 45, 90]      # n_theta_h, n_theta_d, n_phi_d; MERL's own is 90 90 180 (8x the samples, see config/benchmark_100.yaml)
  noise: gaussian-cbrt    # gaussian-cbrt (the default likelihood's own noise: the intervals can be checked against the truth), gaussian-log (the gaussian_log likelihood's own), lognormal (multiplicative: a deliberately misspecified noise model for that likelihood), student-t or none
  sigma: 0.01             # noise sd: of the cube-root values for gaussian-cbrt (sr^-1/3), of ln(1 + value cos theta_i) for gaussian-log, of log values for lognormal and student-t (0.05: a 5% scatter)
  dof: 5.0                # Student-t degrees of freedom (noise: student-t)
  corr_length: 0.0        # correlation length of a smooth noise field, in bins (0: none)
  corr_sigma: 0.0         # sd of that correlated field (log scale)
  dropout: 0.0            # fraction of samples marked invalid at random
  seed: 2012              # base seed; each material gets a seed derived from it and its name

# Sample selection for every fit (see "Fitted samples" in docs/outputs.md and "Data and
# weights" in docs/likelihood.md).
data:
  grazing_cut_deg: 80.0   # drop samples with theta_i or theta_o above this (MERL is unreliable at grazing)
  theta_d_cut_deg: 90.0   # drop samples with theta_d above this (90: keep all)
  weights: uniform        # uniform (each valid sample counts once) or solid_angle (MERL bin measure)

# Maximum-likelihood fits (see docs/likelihood.md).
fit:
  models: [sgd, beckmann, ggx]   # models fitted to every material and channel
  likelihood: gaussian_cbrt      # gaussian_cbrt, student_t_cbrt or gaussian_log (ln(1 + rho cos theta_i), Loew et al. 2012)
  subsample: 20000               # samples used by the multi-start search (0: all); the best start is polished on all samples
  seed: 7                        # seed of the subsample
  engine: auto                   # objective engine: compiled (generated C, needs gcc/$CC), symbolic (CasADi MX, no compiler, slower) or auto (compiled if a compiler works)

# Posterior sampling with emcee (see docs/posterior.md).
posterior:
  model: sgd              # model whose posterior is sampled (sgd, beckmann or ggx)
  subsample: 4000         # samples per likelihood evaluation (stratified over theta_h; a control variate corrects it to all samples; grown 4x and rerun when the exactness check fails)
  scale: sandwich         # honest scale: sandwich (likelihood curvature-adjusted to the sandwich covariance of a misfit model fitted to the residuals), temper (the likelihood to the power temper = n_eff/n) or none (iid)
  exact_draws: 200        # draws at which the exact full-data density is checked against the sampler's after every run
  nwalkers: 32            # emcee walkers
  max_steps: 20000        # stop here even if the chain is shorter than 50 tau
  moves: laplace          # emcee moves: laplace (independence Student-t steps around the mode, plus differential evolution), de or stretch (docs/posterior.md)
  tau_factor: 50          # converged when the chain is at least this many tau_max long
  ess_min: 800            # ... every bulk and tail ESS exceeds this ...
  rhat_max: 1.02          # ... and every split R-hat (each walker a chain) is below this (docs/posterior.md)
  seed: 11
  engine: auto            # as fit.engine: compiled (the walkers' log-likelihood in C, needs gcc/$CC), symbolic (NumPy and CasADi, no compiler, slower) or auto (compiled if a compiler works)
  # Prior overrides, {name: {dist: ..., params}}; unset names keep the defaults of
  # docs/posterior.md: rho_d ~ HalfNormal(1), rho_s ~ HalfNormal(2), alpha ~ LogUniform(1e-6, 2),
  # m ~ LogUniform(1e-4, 2), p ~ Uniform(0, 4), sigma ~ LogUniform(1e-4, 10),
  # nu ~ LogUniform(1, 100), (F0, F1) uniform on F0 in [0, 10], F0 - F1 in [-0.1, 1].
  # Example: priors: {rho_s: {dist: halfnormal, scale: 5.0}}
  priors: {}

# Refit of the G1 approximation (lambda, c, k) over the posterior (see docs/g1fit.md).
g1:
  draws: 400              # posterior draws of (alpha, p) refitted per channel
  seed: 13

# Exports for renderers and analysis tools (results/export/, see docs/outputs.md).
export:
  draws: 10               # posterior draws per walker kept in <material>.idata.nc (with log-likelihood and predictive draws of every subsample point)
  seed: 23                # seed of its prior and posterior-predictive draws

# Sphere renders and CIEDE2000 maps (see docs/render.md).
render:
  enabled: true
  size: 256               # image side in pixels
  spp: 64                 # samples per pixel
  lighting: sky           # sky (gradient with a sun disc) or point
  seed: 17
  engine: auto            # fitted models' BRDF: compiled (one C loop for the three channels, needs gcc/$CC), symbolic (NumPy, no compiler, slower) or auto (compiled if a compiler works)

# Held-out validation (`snakemake --cores 2 validate`, see docs/posterior.md): each material
# is refitted and sampled with one block of its grid held out (an angle range in degrees;
# theta_h and theta_d in [0, 90], phi_d in [0, 180]), and the posterior predictive is checked
# on the held-out samples: results/tables/validation.csv and results/validate/report.html.
validate:
  blocks:
    - {axis: phi_d, deg: [60, 90]}
    - {axis: theta_d, deg: [30, 40]}
  level: 0.95             # central probability of the predictive band
  draws: 200              # posterior draws of the band
  seed: 23

# Simulation-based calibration (`snakemake --cores 2 sbc`, see docs/posterior.md).
sbc:
  replications: 200       # simulated datasets per variant
  model: sgd              # model simulated and fitted (sgd, beckmann or ggx; ggx fits are about 5x faster)
  likelihood: gaussian_cbrt
  grid: [16, 16, 32]      # reduced MERL grid of the simulated data (about 5,800 valid samples inside the cut)
  steps: 1000             # fixed chain length of each replication (in the workflow's 500-step chunks)
  burn: 300               # burn-in discarded before the ranks
  seed: 19
  # iid: the likelihood's own noise; misfit: a structured misfit field on top (3% of the
  # cube-root signal, correlated like the stand-ins' residuals) with all samples, with the
  # default run's subsample of 4000 and its control variate (misfit_subsample), under the
  # power posterior (misfit_temper) and under the iid likelihood (misfit_none)
  variants: [iid, misfit, misfit_subsample, misfit_none]
