# Environment for `snakemake --use-conda`: Python 3.11 and sgdstat from this checkout, with
# the dependency bounds of pyproject.toml (not pinned here; README, "Conda environment").
# conda resolves the path against Snakemake's copy of this file in .snakemake/conda/, so
# `../..` is the working directory: run --use-conda from the checkout's root.
channels:
  - conda-forge
dependencies:
  - python=3.11
  - pip
  - pip:
      - -e ../..
