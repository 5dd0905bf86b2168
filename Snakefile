# sgdstat: fit SGD, Beckmann and GGX Cook-Torrance models to MERL-format measurements,
# sample their posteriors, refit the G1 approximation, and report with intervals.
#
#   snakemake --cores 2                      # embedded default (synthetic materials)
#   snakemake --cores 2 --config source=merl merl_dir=/path/to/merl materials='[chrome]'
#   snakemake --cores 2 sbc                  # simulation-based calibration
#   snakemake --cores 2 validate             # held-out validation
import os

from snakemake.utils import min_version

min_version("8.20")


configfile: os.path.join(workflow.basedir, "config", "config.yaml")


report: "workflow/report/workflow.rst"


include: "workflow/rules/common.smk"
include: "workflow/rules/data.smk"
include: "workflow/rules/fit.smk"
include: "workflow/rules/posterior.smk"
include: "workflow/rules/g1.smk"
include: "workflow/rules/tables.smk"
include: "workflow/rules/report.smk"
include: "workflow/rules/export.smk"
include: "workflow/rules/sbc.smk"
include: "workflow/rules/validate.smk"


rule all:
    default_target: True
    input:
        all_outputs(),
