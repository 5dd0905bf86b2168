"""Measurements and their tables: the MERL binary format (:mod:`.merl_io`), a material's
valid samples per channel with their angles, weights and subsamples (:mod:`.dataset`),
synthetic materials drawn from a model with a noise model (:mod:`.synth`) and the
published tables of Bagher et al. 2012 (:mod:`.reference`, package data in
``sgdstat/published/``)."""
