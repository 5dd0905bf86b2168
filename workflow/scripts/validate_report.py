"""Snakemake script: the held-out validation table and its page (sgdstat.validate)."""

import json
from pathlib import Path

from sgdstat.report import figures
from sgdstat.report.html import figure, page, paragraph, table
from sgdstat.validate import validation_table
from sgdstat.workflow_config import log_to_file

log_to_file(snakemake.log[0])  # noqa: F821
level = float(snakemake.params.level)  # noqa: F821
results = [json.loads(Path(p).read_text()) for p in snakemake.input]  # noqa: F821
rows = validation_table(results)
rows.to_csv(snakemake.output.table, index=False)  # noqa: F821
inside = rows["coverage"].between(0.90, 0.98)
intro = paragraph(
    f"Each material refitted and sampled with a block of its grid held out; the coverage of "
    f"the central {level:.0%} band on the held-out samples, for the posterior predictive "
    "(posterior draws of every parameter, each with its noise) and for the fit with its noise "
    "alone. The held-out samples share the model misfit of their fitted neighbours, so the "
    "parameter uncertainty, which describes how the fit would move under another misfit, "
    "widens the first band beyond what they need where it is large (sharp specular lobes; "
    f"docs/posterior.md). Posterior band within [0.90, 0.98]: {int(inside.sum())} of "
    f"{len(rows)} channel-blocks."
)
sections = [("Coverage", [figure(figures.holdout_coverage(rows, level=level),
                                 "Held-out coverage per channel (shaded: 0.90-0.98)."),
                          table(rows)])]
Path(snakemake.output.page).write_text(page("Held-out validation", sections, intro=intro))  # noqa: F821
