"""Snakemake script: maximum-likelihood fits of every model to one material (three
channels each). ``params.models`` gives the models in the order of ``output``."""

from sgdstat.data.dataset import Material
from sgdstat.pipeline import fit_material
from sgdstat.results import write_json
from sgdstat.workflow_config import log_to_file

log_to_file(snakemake.log[0])  # noqa: F821
cfg = snakemake.params.fit  # noqa: F821
material = Material.from_file(snakemake.input.data, name=snakemake.wildcards.material)  # noqa: F821
for model, output in zip(snakemake.params.models, snakemake.output, strict=True):  # noqa: F821
    result = fit_material(
        material,
        model,
        data=snakemake.params.data,  # noqa: F821
        kind=cfg["likelihood"],
        subsample=cfg["subsample"],
        seed=cfg["seed"],
        engine=cfg["engine"],
    )
    write_json(result, output)
