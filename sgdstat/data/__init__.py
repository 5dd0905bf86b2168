"""Measurements: the MERL binary format (:mod:`.merl_io`) and synthetic materials drawn
from a model with a noise model (:mod:`.synth`). The dataset layer (``sgdstat.dataset``)
and the published tables (``sgdstat.reference``) join this folder once their importers
in the G1 refit have landed."""
