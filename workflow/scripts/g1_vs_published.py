"""Snakemake script: refit the G1 approximation on all 300 published rows and compare.

Expected by the ``g1_vs_published`` rule (``workflow/rules/g1.smk``); see
``docs/g1fit.md``. Reads nothing: the published ``(alpha, p)`` and ``(lambda, c, k)``
are package data (:mod:`sgdstat.data.reference`).

Outputs
-------
``output[0]``
    CSV with columns ``material, channel, lambda, c, k, theta0, max_err, rms_err,
    published_max_err, published_rms_err`` (:func:`sgdstat.g1fit.compare_with_published`).

Log
---
``log[0]``
    Warnings, and the one-line summary (share of rows where our max error is not above
    the published one, median ratio ours/published).
"""

from sgdstat import g1fit
from sgdstat.workflow_config import log_to_file

log = log_to_file(snakemake.log[0])  # noqa: F821
table = g1fit.compare_with_published()
table.to_csv(snakemake.output[0], index=False)  # noqa: F821
print(g1fit.comparison_summary(table), file=log)
