# emcee posterior of one material and channel, started from the maximum-likelihood fit.


rule posterior:
    input:
        data=measurement,
        fit=f"results/fits/{POSTERIOR_MODEL}/{{material}}.json",
    output:
        chain="results/posterior/{material}/{channel}/chain.h5",
        idata="results/posterior/{material}/{channel}/idata.nc",
        summary="results/posterior/{material}/{channel}/summary.csv",
        diagnostics="results/posterior/{material}/{channel}/diagnostics.json",
    log:
        "logs/posterior/{material}/{channel}.log",
    benchmark:
        "results/benchmarks/posterior/{material}/{channel}.tsv"
    params:
        data=config["data"],
        fit=config["fit"],
        posterior=config["posterior"],
        model=POSTERIOR_MODEL,
        seed=lambda wc: material_seed(config["posterior"]["seed"], f"{wc.material}/{wc.channel}"),
    conda:
        "../envs/sgdstat.yaml"
    threads: 1
    resources:
        mem_mb=4000,
        runtime=60,
    script:
        "../scripts/posterior.py"
