"""Snakemake script: one HTML page with the rank histograms and coverage of every SBC variant."""

from pathlib import Path

import pandas as pd

from sgdstat.report.html import image_file, page, paragraph, table
from sgdstat.workflow_config import log_to_file

log_to_file(snakemake.log[0])  # noqa: F821
sections = []
for summary_path in snakemake.input:  # noqa: F821
    folder = Path(summary_path).parent
    summary = pd.read_csv(summary_path)
    parts = [table(summary), image_file(folder / "ranks.png", f"rank histograms, {folder.name}")]
    notes = folder / "report.md"
    if notes.exists():
        parts.insert(0, paragraph(notes.read_text().splitlines()[0]))
    sections.append((folder.name.replace("_", " "), parts))
intro = paragraph(
    "Simulation-based calibration (Talts et al. 2018): parameters drawn from the prior, data "
    "simulated (the likelihood's own noise; in the misfit variants a structured misfit field "
    "on top, whose pseudo-true parameters are the generating ones), fitted and sampled by the "
    "workflow's posterior builder; ranks of the truth among posterior draws must be uniform "
    "and 90% intervals must cover the truth 90% of the time. Under a misfit, sigma estimates "
    "the residuals' scale, which has no pseudo-true value: its rows are not a criterion."
)
Path(snakemake.output[0]).write_text(page("Simulation-based calibration", sections, intro=intro))  # noqa: F821
