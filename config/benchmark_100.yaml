# Benchmark: all 100 published materials, synthetic, full MERL grid.
#   snakemake --cores 2 --configfile config/benchmark_100.yaml
# Per-rule times are written to results/benchmarks/<rule>/...tsv.
materials: all
synthetic:
  grid: [90, 90, 180]
