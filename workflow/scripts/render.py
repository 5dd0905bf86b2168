"""Snakemake script: sphere renders of one material and their CIEDE2000 against the data.

Expected by the ``render`` rule (``workflow/rules/report.smk``); see ``docs/render.md``.

Inputs
------
``input.data``
    The material's MERL ``.binary`` file.
``input.fits``
    Maximum-likelihood fit JSON files, one per model (``results/fits/{model}/{material}.json``,
    written by :func:`sgdstat.pipeline.fit_material`); each becomes a render labelled by
    its model name (``sgd``, ``beckmann``, ``ggx``).
``input.summaries``
    Posterior ``summary.csv`` of the red, green and blue channels, in that order; their
    ``mean`` column gives the render labelled ``<posterior model>_posterior_mean``.

Params
------
``params.render``
    The config ``render`` section: ``size`` (image side), ``spp`` (samples per pixel),
    ``lighting`` (``sky`` or ``point``), ``seed``, ``engine`` (the fitted BRDFs' route).
``params.posterior_model`` (optional)
    Model of the posterior summaries; defaults to ``config["posterior"]["model"]``.

Outputs
-------
``output.stats``
    ``delta_e.csv``: columns ``material, model, mean_delta_e, p95_delta_e, n_pixels``, one
    row per fitted render (Delta E = CIEDE2000 against the data render, over the sphere).
``output.images``
    Folder with ``data.png``, ``<label>.png`` per fit and ``<label>_delta_e.png`` heat maps
    (one colour scale per material).

Log: ``log[0]`` receives stderr (progress and warnings).
"""

import sys

from sgdstat.data.merl_io import read_merl
from sgdstat.render.compare import (
    load_fit,
    load_posterior_mean,
    render_comparison,
    write_comparison,
)
from sgdstat.workflow_config import log_to_file

log_to_file(snakemake.log[0])  # noqa: F821
cfg = snakemake.params.render  # noqa: F821
material = snakemake.wildcards.material  # noqa: F821
posterior_model = getattr(snakemake.params, "posterior_model", None)  # noqa: F821
posterior_model = posterior_model or snakemake.config["posterior"]["model"]  # noqa: F821

fits = dict(load_fit(path) for path in snakemake.input.fits)  # noqa: F821
fits = {model: (model, params) for model, params in fits.items()}
fits[f"{posterior_model}_posterior_mean"] = (
    posterior_model,
    load_posterior_mean(list(snakemake.input.summaries), posterior_model),  # noqa: F821
)
comparison = render_comparison(
    read_merl(snakemake.input.data),  # noqa: F821
    fits,
    lighting=cfg["lighting"],
    resolution=cfg["size"],
    spp=cfg["spp"],
    seed=cfg["seed"],
    engine=cfg["engine"],
)
write_comparison(comparison, snakemake.output.images, snakemake.output.stats, material=material)  # noqa: F821
for row in comparison.rows:
    print(
        f"{material} {row['model']}: mean Delta E {row['mean_delta_e']:.3f}, "
        f"95th percentile {row['p95_delta_e']:.3f}",
        file=sys.stderr,
    )
