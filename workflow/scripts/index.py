"""Snakemake script: results/index.html, every material with summary numbers and links.

Inputs: ``reports`` (one HTML per material), ``sgd`` (sgd_params.csv), ``comparison``
(model_comparison.csv). Params: ``materials``, ``models``. Output: ``results/index.html``.
"""

from pathlib import Path

import pandas as pd

from sgdstat.report.index import index_page
from sgdstat.workflow_config import log_to_file

log = log_to_file(snakemake.log[0])  # noqa: F821
inp = snakemake.input  # noqa: F821
params = snakemake.params  # noqa: F821
out = Path(snakemake.output[0])  # noqa: F821
reports = dict(zip(params.materials, inp.reports, strict=True))
html = index_page(pd.read_csv(inp.sgd), pd.read_csv(inp.comparison), reports, params.models,
                  base=out.parent)
out.write_text(html, encoding="utf-8")
print(f"wrote {out} with {len(reports)} materials", file=log)
