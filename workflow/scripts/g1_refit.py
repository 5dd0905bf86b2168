"""Snakemake script: refit of the G1 approximation over the SGD posterior of each channel
of one material.

Inputs: ``input.idata`` (posterior draws, one file per channel in the order of
``params.channels``), ``input.fit`` (the SGD fit JSON: the ML points). Params: ``g1``
(``draws``: number of posterior draws refitted per channel), ``channels``, ``seeds`` (one
per channel). Outputs: one G1 JSON per channel, of
:func:`sgdstat.g1fit.g1_posterior_refit`.
"""

from sgdstat.g1fit import g1_posterior_refit
from sgdstat.models.registry import get_model
from sgdstat.posterior.summary import read_posterior, select_draws
from sgdstat.results import FitFile, write_g1
from sgdstat.workflow_config import log_to_file

log = log_to_file(snakemake.log[0])  # noqa: F821
params = snakemake.params  # noqa: F821
material = snakemake.wildcards.material  # noqa: F821
fit = FitFile.read(snakemake.input.fit, "model", "channels")  # noqa: F821
if not get_model(fit.model).g1_approximation:
    raise ValueError(f"material {material!r}: the G1 refit needs the SGD posterior, not "
                     f"{fit.model!r}")
jobs = zip(params.channels, params.seeds, snakemake.input.idata, snakemake.output,  # noqa: F821
           strict=True)
for channel, seed, idata, output in jobs:
    ml = fit.params(channel, ("alpha", "p"))
    draws = select_draws(read_posterior(idata), ("alpha", "p"), int(params.g1["draws"]), int(seed))
    print(f"{material} {channel}: refitting G1 on {len(draws['alpha'])} draws", file=log,
          flush=True)
    result = g1_posterior_refit(draws["alpha"], draws["p"], alpha_ml=ml["alpha"], p_ml=ml["p"],
                                material=material, channel=channel)
    print(f"{material} {channel}: ML point {result['point']}", file=log, flush=True)
    write_g1(result, output)
