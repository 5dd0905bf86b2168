# Exports of every material for renderers and analysis tools (docs/outputs.md, "Exports"):
# the SGD fit as a bbm .fit line, the Beckmann and GGX fits as Mitsuba 3 BSDFs, and the
# posterior of the three channels as one ArviZ InferenceData.


rule export_bbm:
    input:
        fit="results/fits/sgd/{material}.json",
        g1=expand("results/g1/{{material}}/{channel}.json", channel=CHANNELS),
    output:
        report(
            "results/export/{material}/{material}.fit",
            caption="../report/export.rst",
            category="Exports",
            labels={"material": "{material}", "format": "bbm"},
        ),
    log:
        "logs/export/{material}.bbm.log",
    priority: PRIORITY["export"]
    conda:
        "../envs/sgdstat.yaml"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    script:
        "../scripts/export.py"


rule export_mitsuba:
    input:
        fit="results/fits/{model}/{material}.json",
    output:
        report(
            "results/export/{material}/{material}_{model}.xml",
            caption="../report/export.rst",
            category="Exports",
            labels={"material": "{material}", "format": "mitsuba {model}"},
        ),
    log:
        "logs/export/{material}.{model}.log",
    wildcard_constraints:
        model="beckmann|ggx",
    priority: PRIORITY["export"]
    conda:
        "../envs/sgdstat.yaml"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    script:
        "../scripts/export.py"


# The InferenceData is not a report() output: the report would embed it (tens of MB).
rule export_idata:
    input:
        data=measurement,
        fit=f"results/fits/{POSTERIOR_MODEL}/{{material}}.json",
        idata=per_channel("idata.nc"),
        chain=per_channel("chain.h5"),
        diagnostics=per_channel("diagnostics.json"),
    output:
        "results/export/{material}/{material}.idata.nc",
    log:
        "logs/export/{material}.idata.log",
    benchmark:
        "results/benchmarks/export_idata/{material}.tsv"
    priority: PRIORITY["export"]
    conda:
        "../envs/sgdstat.yaml"
    threads: 1
    resources:
        mem_mb=4000,
        runtime=20,
    params:
        posterior=config["posterior"],
        draws=config["export"]["draws"],
        seed=lambda wc: material_seed(config["export"]["seed"], wc.material),
    script:
        "../scripts/export.py"
