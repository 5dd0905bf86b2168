# Maximum-likelihood fits of every model to every material: one job per material, its
# models and channels in turn (one process: imports, data and sample geometry shared).


rule fit:
    input:
        data=measurement,
        summary="results/data/{material}.summary.json",
    output:
        expand("results/fits/{model}/{{material}}.json", model=FITTED_MODELS),
    log:
        "logs/fit/{material}.log",
    benchmark:
        "results/benchmarks/fit/{material}.tsv"
    priority: PRIORITY["fit"]
    conda:
        "../envs/sgdstat.yaml"
    threads: 1
    resources:
        mem_mb=4000,
        runtime=60,
    params:
        data=config["data"],
        fit=config["fit"],
        models=FITTED_MODELS,
    script:
        "../scripts/fit.py"
