# Snakemake profile for a SLURM cluster (snakemake-executor-plugin-slurm).
#   snakemake --profile workflow/profiles/slurm \
#       --default-resources slurm_partition=<partition> slurm_account=<account>
# Memory (mem_mb) and run time (runtime, minutes) of every rule are in its resources:
# (workflow/rules/*.smk); each job asks for as many CPUs as the rule's threads.
# Set the two placeholders below to your site's partition (`sinfo -s` lists them) and
# account (`sacctmgr show associations user=$USER`, or drop the key and pass
# --slurm-no-account where the site has none), here or on the command line as above
# (command-line default-resources replace this block).
executor: slurm
jobs: 200                 # jobs queued at once
latency-wait: 60          # seconds to wait for outputs on a shared file system
retries: 1                # resubmit a failed job once (node failures)
keep-going: true          # a bad material does not stop the others
rerun-incomplete: true
printshellcmds: true
default-resources:
  slurm_partition: "<partition>"   # placeholder: your partition
  slurm_account: "<account>"       # placeholder: your account
