"""Snakemake script: the self-contained HTML report of one material (docs/outputs.md).

Inputs: the ``report`` rule's (data, fits, idata, summaries, diagnostics, g1, metrics,
renders and render_images, the last two empty without renders). Params: ``data``,
``posterior_model``, ``source``, ``seed``. Output: ``results/reports/{material}.html``.
"""

from pathlib import Path

from sgdstat.report.inputs import load_material_inputs
from sgdstat.report.material import material_report
from sgdstat.workflow_config import log_to_file

log = log_to_file(snakemake.log[0])  # noqa: F821
inp = snakemake.input  # noqa: F821
params = snakemake.params  # noqa: F821
inputs = load_material_inputs(
    inp.data, fits=inp.fits, idata=inp.idata, summaries=inp.summaries,
    diagnostics=inp.diagnostics, g1=inp.g1, metrics=inp.metrics, renders=inp.renders,
    render_images=inp.render_images[0] if inp.render_images else None,
    name=snakemake.wildcards.material,  # noqa: F821
)
html = material_report(inputs, data_config=params.data, posterior_model=params.posterior_model,
                       source=params.source, seed=int(params.seed))
Path(snakemake.output[0]).write_text(html, encoding="utf-8")  # noqa: F821
print(f"wrote {snakemake.output[0]} ({len(html) / 1e6:.1f} MB)", file=log)  # noqa: F821
