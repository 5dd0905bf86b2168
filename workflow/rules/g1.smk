# Refit of the shadowing approximation G1 ~ (lambda, c, k, theta0) over the SGD posterior
# (one job per material, its three channels in turn),
# and the comparison with the published approximation on all 300 published rows.


rule g1_refit:
    input:
        idata=per_channel("idata.nc"),
        fit=f"results/fits/{POSTERIOR_MODEL}/{{material}}.json",
    output:
        expand("results/g1/{{material}}/{channel}.json", channel=CHANNELS),
    log:
        "logs/g1_refit/{material}.log",
    benchmark:
        "results/benchmarks/g1_refit/{material}.tsv"
    priority: PRIORITY["g1_refit"]
    conda:
        "../envs/sgdstat.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=45,
    params:
        g1=config["g1"],
        channels=CHANNELS,
        seeds=channel_seeds("g1"),
    script:
        "../scripts/g1_refit.py"


rule g1_vs_published:
    output:
        report(
            "results/tables/g1_vs_published.csv",
            caption="../report/g1_vs_published.rst",
            category="Tables",
        ),
    log:
        "logs/g1_vs_published.log",
    benchmark:
        "results/benchmarks/g1_vs_published.tsv"
    conda:
        "../envs/sgdstat.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=30,
    script:
        "../scripts/g1_vs_published.py"
