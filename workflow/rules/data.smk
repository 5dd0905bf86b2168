# Measurements: synthesise the embedded default, or check the user's MERL files.


rule synthesise:
    output:
        "results/data/{material}.binary",
    log:
        "logs/synthesise/{material}.log",
    benchmark:
        "results/benchmarks/synthesise/{material}.tsv"
    priority: PRIORITY["synthesise"]
    conda:
        "../envs/sgdstat.yaml"
    threads: 1
    resources:
        mem_mb=1500,
        runtime=10,
    params:
        synthetic=config["synthetic"],
        seed=lambda wc: material_seed(config["synthetic"]["seed"], wc.material),
    script:
        "../scripts/synthesise.py"


rule check_data:
    input:
        measurement,
    output:
        "results/data/{material}.summary.json",
    log:
        "logs/check_data/{material}.log",
    benchmark:
        "results/benchmarks/check_data/{material}.tsv"
    priority: PRIORITY["check_data"]
    conda:
        "../envs/sgdstat.yaml"
    threads: 1
    resources:
        mem_mb=1500,
        runtime=10,
    params:
        data=config["data"],
    script:
        "../scripts/check_data.py"
