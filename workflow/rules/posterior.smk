# emcee posterior of one material, its three channels in turn (one process: the imports,
# the compiled kernels and the angle layout of the samples are shared by the channels),
# each started from its maximum-likelihood fit.


rule posterior:
    input:
        data=measurement,
        fit=f"results/fits/{POSTERIOR_MODEL}/{{material}}.json",
    output:
        chain=per_channel("chain.h5"),
        idata=per_channel("idata.nc"),
        summary=per_channel("summary.csv"),
        diagnostics=per_channel("diagnostics.json"),
    log:
        "logs/posterior/{material}.log",
    benchmark:
        "results/benchmarks/posterior/{material}.tsv"
    priority: PRIORITY["posterior"]
    conda:
        "../envs/sgdstat.yaml"
    threads: 1
    resources:
        mem_mb=4000,
        runtime=120,
    params:
        data=config["data"],
        fit=config["fit"],
        posterior=config["posterior"],
        model=POSTERIOR_MODEL,
        channels=CHANNELS,
        seeds=channel_seeds("posterior"),
    script:
        "../scripts/posterior.py"
