"""Snakemake script: held-out validation of one material (sgdstat.validate)."""

from sgdstat.data.dataset import Material
from sgdstat.results import write_json
from sgdstat.validate import Block, validate_material
from sgdstat.workflow_config import log_to_file

log_to_file(snakemake.log[0])  # noqa: F821
params = snakemake.params  # noqa: F821
cfg = params.validate
material = Material.from_file(snakemake.input.data, name=snakemake.wildcards.material)  # noqa: F821
result = validate_material(
    material,
    [Block.from_config(b) for b in cfg["blocks"]],
    model=params.model,
    data=params.data,
    fit=params.fit,
    posterior=params.posterior,
    seeds=params.seeds,
    level=float(cfg["level"]),
    ndraws=int(cfg["draws"]),
    seed=int(cfg["seed"]),
)
write_json(result, snakemake.output[0])  # noqa: F821
