# Per-material metrics of every model, and the tables of results/tables/.


rule metrics:
    input:
        data=measurement,
        fits=expand("results/fits/{model}/{{material}}.json", model=FIT_MODELS),
    output:
        "results/metrics/{material}.json",
    log:
        "logs/metrics/{material}.log",
    benchmark:
        "results/benchmarks/metrics/{material}.tsv"
    priority: PRIORITY["metrics"]
    conda:
        "../envs/sgdstat.yaml"
    threads: 1
    resources:
        mem_mb=4000,
        runtime=20,
    params:
        data=config["data"],
        fit=config["fit"],
        models=FIT_MODELS,
    script:
        "../scripts/metrics.py"


rule tables:
    input:
        unpack(table_inputs),
    output:
        sgd=report(
            "results/tables/sgd_params.csv",
            caption="../report/sgd_params.rst",
            category="Tables",
        ),
        g1=report(
            "results/tables/g1_params.csv",
            caption="../report/g1_params.rst",
            category="Tables",
        ),
        others=[
            report(
                f"results/tables/{m}_params.csv",
                caption="../report/model_params.rst",
                category="Tables",
            )
            for m in FIT_MODELS
            if m != "sgd"
        ],
        comparison=report(
            "results/tables/model_comparison.csv",
            caption="../report/model_comparison.rst",
            category="Tables",
        ),
        vs_published=report(
            "results/tables/vs_published.csv",
            caption="../report/vs_published.rst",
            category="Tables",
        ),
        latex=[
            f"results/tables/{name}.tex"
            for name in ["sgd_params", "g1_params", "model_comparison", "vs_published"]
            + [f"{m}_params" for m in FIT_MODELS if m != "sgd"]
        ],
    log:
        "logs/tables.log",
    benchmark:
        "results/benchmarks/tables.tsv"
    conda:
        "../envs/sgdstat.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    params:
        materials=MATERIALS,
        models=FIT_MODELS,
        posterior_model=POSTERIOR_MODEL,
    script:
        "../scripts/tables.py"
