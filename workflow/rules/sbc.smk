# Simulation-based calibration (Talts et al. 2018): `snakemake --cores 2 sbc`.
SBC_VARIANTS = config["sbc"]["variants"]


rule sbc_variant:
    output:
        ranks="results/sbc/{variant}/ranks.csv",
        summary="results/sbc/{variant}/summary.csv",
        histogram="results/sbc/{variant}/ranks.png",
    log:
        "logs/sbc/{variant}.log",
    benchmark:
        "results/benchmarks/sbc/{variant}.tsv"
    wildcard_constraints:
        variant="|".join(SBC_VARIANTS),
    conda:
        "../envs/sgdstat.yaml"
    threads: 1
    resources:
        mem_mb=3000,
        runtime=240,
    params:
        sbc=config["sbc"],
        posterior=config["posterior"],
        fit=config["fit"],
    script:
        "../scripts/sbc.py"


rule sbc:
    input:
        expand("results/sbc/{variant}/summary.csv", variant=SBC_VARIANTS),
    output:
        "results/sbc/report.html",
    log:
        "logs/sbc/report.log",
    conda:
        "../envs/sgdstat.yaml"
    script:
        "../scripts/sbc_report.py"
