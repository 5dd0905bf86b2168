# Tiny configuration for CI and quick checks: one material on a reduced grid, short chains.
source: synthetic
materials: [green-plastic]
synthetic:
  grid: [24, 24, 48]
fit:
  subsample: 5000
posterior:
  subsample: 3000
  nwalkers: 24
  max_steps: 6000
g1:
  draws: 50
render:
  size: 48
  spp: 8
sbc:
  replications: 20
  grid: [8, 8, 16]
