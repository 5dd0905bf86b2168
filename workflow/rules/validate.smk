# Held-out validation (`snakemake --cores 2 validate`): each material refitted and sampled
# with blocks of its grid held out, the posterior predictive checked on the held-out
# samples (sgdstat.validate, docs/posterior.md).
VALIDATE_BLOCKS = config["validate"]["blocks"]


rule validate_material:
    input:
        data=measurement,
    output:
        "results/validate/{material}.json",
    log:
        "logs/validate/{material}.log",
    benchmark:
        "results/benchmarks/validate/{material}.tsv"
    conda:
        "../envs/sgdstat.yaml"
    threads: 1
    resources:
        mem_mb=6000,
        runtime=240,
    params:
        data=config["data"],
        fit=config["fit"],
        posterior=config["posterior"],
        validate=config["validate"],
        model=POSTERIOR_MODEL,
        seeds=channel_seeds("posterior"),
    script:
        "../scripts/validate.py"


rule validate:
    input:
        expand("results/validate/{material}.json", material=MATERIALS),
    output:
        table=report(
            "results/tables/validation.csv",
            caption="../report/validation.rst",
            category="Tables",
        ),
        page=report(
            "results/validate/report.html",
            caption="../report/validation.rst",
            category="Validation",
        ),
    log:
        "logs/validate/report.log",
    conda:
        "../envs/sgdstat.yaml"
    params:
        level=config["validate"]["level"],
    script:
        "../scripts/validate_report.py"
