# Default workflow profile: Snakemake loads it for every run of this workflow (it looks
# for profiles/default next to the Snakefile; `--workflow-profile none` skips it).
keep-going: true          # a bad input file fails only its material's jobs
rerun-incomplete: true    # after an interruption, redo the jobs that did not finish
printshellcmds: true
# Snakemake's default job-rate limit (100 jobs per 1 s) makes the scheduler re-run its
# job selection over every ready job once a second while jobs run. With the 804 jobs of
# config/benchmark_100.yaml that kept the main Snakemake process at 43% of a core on a
# 2-core machine. A limit per 10 s re-runs the selection every 10 s (it still runs
# whenever a job finishes). Longer spans cost more at exit: Snakemake waits for its last
# re-run timer, up to one span, before it returns.
max-jobs-per-timespan: 1000/10s
