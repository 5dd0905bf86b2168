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
    params:
        data=config["data"],
        fit=config["fit"],
        models=FITTED_MODELS,
    conda:
        "../envs/sgdstat.yaml"
    priority: PRIORITY["fit"]
    threads: 1
    resources:
        mem_mb=4000,
        runtime=60,
    script:
        "../scripts/fit.py"
