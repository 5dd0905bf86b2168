"""Snakemake script: synthesise one material's MERL-format file from the published table."""

from sgdstat.data.merl_io import write_merl
from sgdstat.data.synth import synthesize
from sgdstat.workflow_config import log_to_file, noise_model

log = log_to_file(snakemake.log[0])  # noqa: F821
cfg = snakemake.params.synthetic  # noqa: F821
material = snakemake.wildcards.material  # noqa: F821
print(f"synthesising {material} ({cfg['model']}, grid {cfg['grid']})", file=log)
data = synthesize(
    cfg["model"],
    material,
    dims=tuple(cfg["grid"]),
    noise=noise_model(cfg),
    seed=snakemake.params.seed,  # noqa: F821
    name=material,
)
write_merl(snakemake.output[0], data.values)  # noqa: F821
