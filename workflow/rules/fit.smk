# Maximum-likelihood fits of every model to every material (three channels per job).


rule fit:
    input:
        data=measurement,
        summary="results/data/{material}.summary.json",
    output:
        "results/fits/{model}/{material}.json",
    log:
        "logs/fit/{model}/{material}.log",
    benchmark:
        "results/benchmarks/fit/{model}/{material}.tsv"
    params:
        data=config["data"],
        fit=config["fit"],
    conda:
        "../envs/sgdstat.yaml"
    threads: 1
    resources:
        mem_mb=4000,
        runtime=30,
    script:
        "../scripts/fit.py"
