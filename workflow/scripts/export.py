"""Snakemake script of the rules export_bbm, export_mitsuba and export_idata (one file
each, see workflow/rules/export.smk); the library functions are those of
``sgdstat export`` (sgdstat.export.files)."""

from pathlib import Path

from sgdstat.export.files import export_bbm, export_idata, export_mitsuba
from sgdstat.posterior.sampler import settings_from_config
from sgdstat.workflow_config import log_to_file

log = log_to_file(snakemake.log[0])  # noqa: F821
inp = snakemake.input  # noqa: F821
out = snakemake.output[0]  # noqa: F821
rule = snakemake.rule  # noqa: F821
if rule == "export_bbm":
    export_bbm(inp.fit, Path(inp.g1[0]).parent, out)
elif rule == "export_mitsuba":
    export_mitsuba(inp.fit, out)
else:
    params = snakemake.params  # noqa: F821
    export_idata(inp.data, inp.fit, Path(inp.diagnostics[0]).parent.parent, out,
                 prior_config=settings_from_config(params.posterior)["prior_config"],
                 draws=int(params.draws), seed=int(params.seed))
print(f"wrote {out}", file=log)
