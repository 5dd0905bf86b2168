# Sphere renders, per-material uncertainty reports and the index page.


rule render:
    input:
        data=measurement,
        fits=expand("results/fits/{model}/{{material}}.json", model=FIT_MODELS),
        summaries=expand("results/posterior/{{material}}/{channel}/summary.csv", channel=CHANNELS),
    output:
        stats="results/renders/{material}/delta_e.csv",
        images=directory("results/renders/{material}/images"),
    log:
        "logs/render/{material}.log",
    benchmark:
        "results/benchmarks/render/{material}.tsv"
    priority: PRIORITY["render"]
    conda:
        "../envs/sgdstat.yaml"
    threads: 1
    resources:
        mem_mb=3000,
        runtime=20,
    params:
        render=config["render"],
        models=FIT_MODELS,
    script:
        "../scripts/render.py"


rule report:
    input:
        data=measurement,
        fits=expand("results/fits/{model}/{{material}}.json", model=FIT_MODELS),
        idata=expand("results/posterior/{{material}}/{channel}/idata.nc", channel=CHANNELS),
        summaries=expand("results/posterior/{{material}}/{channel}/summary.csv", channel=CHANNELS),
        diagnostics=expand(
            "results/posterior/{{material}}/{channel}/diagnostics.json", channel=CHANNELS
        ),
        g1=expand("results/g1/{{material}}/{channel}.json", channel=CHANNELS),
        metrics="results/metrics/{material}.json",
        renders=lambda wc: render_stats([wc.material]),
        render_images=lambda wc: render_images([wc.material]),
    output:
        report(
            "results/reports/{material}.html",
            caption="../report/material.rst",
            category="Materials",
            labels={"material": "{material}"},
        ),
    log:
        "logs/report/{material}.log",
    benchmark:
        "results/benchmarks/report/{material}.tsv"
    priority: PRIORITY["report"]
    conda:
        "../envs/sgdstat.yaml"
    threads: 1
    resources:
        mem_mb=3000,
        runtime=20,
    params:
        data=config["data"],
        models=FIT_MODELS,
        posterior_model=POSTERIOR_MODEL,
        source=config["source"],
        seed=lambda wc: material_seed(config["posterior"]["seed"], f"report/{wc.material}"),
    script:
        "../scripts/report.py"


rule index:
    input:
        reports=expand("results/reports/{material}.html", material=MATERIALS),
        sgd="results/tables/sgd_params.csv",
        comparison="results/tables/model_comparison.csv",
        images=render_images(MATERIALS),
        vs_published=vs_published_table(),
    output:
        index="results/index.html",
        thumbnails=directory("results/thumbnails"),
    log:
        "logs/index.log",
    conda:
        "../envs/sgdstat.yaml"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    params:
        materials=MATERIALS,
        models=FIT_MODELS,
        # the data and the ML fit of the posterior's model (its posterior mean if not fitted)
        thumbnails=[
            "data",
            (
                POSTERIOR_MODEL
                if POSTERIOR_MODEL in FIT_MODELS
                else f"{POSTERIOR_MODEL}_posterior_mean"
            ),
        ],
    script:
        "../scripts/index.py"
