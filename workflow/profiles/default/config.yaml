# Loaded automatically by `snakemake` in this repository (local runs).
keep-going: true          # a bad input file fails only its material's jobs
rerun-incomplete: true    # after an interruption, redo the jobs that did not finish
printshellcmds: true
