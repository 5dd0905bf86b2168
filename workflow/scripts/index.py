"""Snakemake script: results/index.html, the error figure and every material with its
sphere thumbnails, summary numbers and report link.

Inputs: ``reports`` (one HTML per material), ``sgd`` (sgd_params.csv), ``comparison``
(model_comparison.csv), ``images`` (render image folders, one per material, or none when
rendering is disabled), ``vs_published`` (vs_published.csv, when a material is
published). Params: ``materials``, ``models``, ``thumbnails`` (render labels to show).
Outputs: ``index`` (results/index.html) and ``thumbnails`` (their folder).
"""

from pathlib import Path

import pandas as pd

from sgdstat.report.index import index_page, write_thumbnails
from sgdstat.workflow_config import log_to_file

log = log_to_file(snakemake.log[0])  # noqa: F821
inp = snakemake.input  # noqa: F821
params = snakemake.params  # noqa: F821
out = snakemake.output  # noqa: F821
index = Path(out.index)
reports = dict(zip(params.materials, inp.reports, strict=True))
images = dict(zip(params.materials, inp.images, strict=True)) if inp.images else {}
thumbnails = write_thumbnails(images, params.thumbnails, out.thumbnails)
vs_published = pd.read_csv(inp.vs_published[0]) if inp.get("vs_published") else None
html = index_page(pd.read_csv(inp.sgd), pd.read_csv(inp.comparison), reports, params.models,
                  base=index.parent, thumbnails=thumbnails, vs_published=vs_published)
index.write_text(html, encoding="utf-8")
print(f"wrote {index} with {len(reports)} materials and {len(images)} thumbnail rows", file=log)
