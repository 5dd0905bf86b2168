"""Snakemake script: emcee posteriors of one material, channel by channel (chain, idata,
summary, diagnostics of each). The outputs are lists in the order of ``params.channels``,
with one seed per channel in ``params.seeds``."""

import sys
import time
from pathlib import Path

from sgdstat.data.dataset import Material
from sgdstat.pipeline import sample_channel
from sgdstat.results import FitFile, write_diagnostics, write_summary
from sgdstat.workflow_config import log_to_file

log_to_file(snakemake.log[0])  # noqa: F821
out = snakemake.output  # noqa: F821
params = snakemake.params  # noqa: F821
material = Material.from_file(snakemake.input.data, name=snakemake.wildcards.material)  # noqa: F821
fit = FitFile.read(snakemake.input.fit)  # noqa: F821
name = material.name
for i, (channel, seed) in enumerate(zip(params.channels, params.seeds, strict=True)):
    print(f"{name} {channel}: sampling the {params.model} posterior", file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    result = sample_channel(
        material,
        fit,
        channel,
        data=params.data,
        posterior=params.posterior,
        seed=seed,
        backend_path=Path(out.chain[i]),
    )
    result.inference_data().to_netcdf(out.idata[i])
    write_summary(result.table, out.summary[i])
    write_diagnostics(result.report(), out.diagnostics[i])
    diag = result.diagnostics
    state = "converged" if diag.converged else f"NOT converged ({diag.reason})"
    print(f"{name} {channel}: {state} after {diag.nsteps} steps, "
          f"{time.perf_counter() - t0:.1f} s",
          file=sys.stderr, flush=True)
