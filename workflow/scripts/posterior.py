"""Snakemake script: emcee posterior of one material and channel (chain, idata, summary)."""

import json
from pathlib import Path

from sgdstat.dataset import Material
from sgdstat.pipeline import sample_channel
from sgdstat.workflow_config import log_to_file

log_to_file(snakemake.log[0])  # noqa: F821
out = snakemake.output  # noqa: F821
material = Material.from_file(snakemake.input.data, name=snakemake.wildcards.material)  # noqa: F821
with open(snakemake.input.fit) as fh:  # noqa: F821
    fit = json.load(fh)
chain = Path(out.chain)
result = sample_channel(
    material,
    fit,
    snakemake.wildcards.channel,  # noqa: F821
    data=snakemake.params.data,  # noqa: F821
    posterior=snakemake.params.posterior,  # noqa: F821
    seed=snakemake.params.seed,  # noqa: F821
    backend_path=chain,
)
result.inference_data().to_netcdf(out.idata)
result.table.to_csv(out.summary, index_label="parameter")
with open(out.diagnostics, "w") as fh:
    json.dump(result.report(), fh, indent=1)
