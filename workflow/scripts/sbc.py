"""Snakemake script: one simulation-based calibration variant (see docs/posterior.md)."""

from pathlib import Path

from sgdstat.posterior.sbc import run_variant, write_report
from sgdstat.workflow_config import log_to_file

log = log_to_file(snakemake.log[0])  # noqa: F821
cfg = snakemake.params.sbc  # noqa: F821
variant = snakemake.wildcards.variant  # noqa: F821
print(f"SBC {variant}: {cfg['replications']} replications on grid {cfg['grid']}", file=log)
result = run_variant(
    variant,
    replications=int(cfg["replications"]),
    grid=tuple(cfg["grid"]),
    seed=int(cfg["seed"]),
    model=cfg["model"],
    kind=cfg["likelihood"],
    nsteps=int(cfg["steps"]),
    burn=int(cfg["burn"]),
)
outdir = Path(snakemake.output.summary).parent  # noqa: F821
paths = write_report(result, outdir, nbins=10, title=f"SBC {variant}")
print(f"wrote {paths}", file=log)
