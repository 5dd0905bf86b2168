"""Snakemake script: maximum-likelihood fits of one model to one material (three channels)."""

import json

from sgdstat.dataset import Material
from sgdstat.pipeline import fit_material
from sgdstat.workflow_config import log_to_file

log_to_file(snakemake.log[0])  # noqa: F821
cfg = snakemake.params.fit  # noqa: F821
material = Material.from_file(snakemake.input.data, name=snakemake.wildcards.material)  # noqa: F821
result = fit_material(
    material,
    snakemake.wildcards.model,  # noqa: F821
    data=snakemake.params.data,  # noqa: F821
    kind=cfg["likelihood"],
    subsample=cfg["subsample"],
    seed=cfg["seed"],
    engine=cfg["engine"],
)
with open(snakemake.output[0], "w") as fh:  # noqa: F821
    json.dump(result, fh, indent=1)
