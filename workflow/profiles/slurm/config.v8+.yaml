# Snakemake profile for a SLURM cluster (snakemake-executor-plugin-slurm).
#   snakemake --profile workflow/profiles/slurm
# Set your partition (and account, if your site needs one) below or on the command line:
#   snakemake --profile workflow/profiles/slurm --default-resources slurm_partition=short
executor: slurm
jobs: 200                 # jobs queued at once
latency-wait: 60          # seconds to wait for outputs on a shared file system
retries: 1                # resubmit a failed job once (node failures)
keep-going: true          # a bad material does not stop the others
rerun-incomplete: true
printshellcmds: true
default-resources:
  slurm_partition: "normal"
  mem_mb: 2000
  runtime: 30             # minutes
  cpus_per_task: 1
set-resources:
  fit:                     # one job per material, every model in turn
    mem_mb: 4000
    runtime: 60
  posterior:               # one job per material, its three channels in turn
    mem_mb: 4000
    runtime: 240
  render:
    mem_mb: 3000
    runtime: 30
  sbc_variant:
    mem_mb: 3000
    runtime: 480
