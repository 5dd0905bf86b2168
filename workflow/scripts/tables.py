"""Snakemake script: the CSV and LaTeX tables of results/tables/ (see docs/outputs.md).

Inputs (``table_inputs`` in ``common.smk``): fits, metrics, posterior summaries and
diagnostics, G1 refits, render statistics (possibly none). Params: ``materials``,
``models``, ``posterior_model``. Outputs: one CSV per table; each ``.tex`` sits next to
its CSV (``write_table``); a table goes to the output whose file stem is its name.
"""

from pathlib import Path

from sgdstat.tables import build_tables, load_inputs, write_table
from sgdstat.workflow_config import log_to_file

log = log_to_file(snakemake.log[0])  # noqa: F821
inp = snakemake.input  # noqa: F821
out = snakemake.output  # noqa: F821
params = snakemake.params  # noqa: F821
inputs = load_inputs(fits=inp.fits, metrics=inp.metrics, summaries=inp.summaries,
                     diagnostics=inp.diagnostics, g1=inp.g1, renders=inp.renders)
tables = build_tables(inputs, params.materials, params.models,
                      posterior_model=params.posterior_model)
paths = {Path(p).stem: p for p in [out.sgd, out.g1, out.comparison, out.vs_published, *out.others]}
for name, table in tables.items():
    for path in write_table(table, paths[name]):
        print(f"wrote {path} ({len(table)} rows)", file=log)
