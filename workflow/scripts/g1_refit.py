"""Snakemake script: refit of the G1 approximation over the SGD posterior of one channel.

Inputs: ``input.idata`` (posterior draws), ``input.fit`` (the SGD fit JSON: the ML point).
Params: ``g1`` (``draws``: number of posterior draws refitted), ``seed``. Output: the G1
JSON of :func:`sgdstat.evaluate.g1_posterior_refit`.
"""

import json

from sgdstat.evaluate import g1_posterior_refit, select_draws
from sgdstat.posterior.summary import read_posterior
from sgdstat.workflow_config import log_to_file

log = log_to_file(snakemake.log[0])  # noqa: F821
material = snakemake.wildcards.material  # noqa: F821
channel = snakemake.wildcards.channel  # noqa: F821
with open(snakemake.input.fit) as fh:  # noqa: F821
    fit = json.load(fh)
if fit["model"] != "sgd":
    raise ValueError(f"material {material!r}, channel {channel}: the G1 refit needs the SGD "
                     f"posterior, not {fit['model']!r}")
ml = fit["channels"][channel]["params"]
posterior = read_posterior(snakemake.input.idata)  # noqa: F821
draws = select_draws(posterior, ("alpha", "p"), int(snakemake.params.g1["draws"]),  # noqa: F821
                     int(snakemake.params.seed))  # noqa: F821
print(f"{material} {channel}: refitting G1 on {len(draws['alpha'])} draws", file=log)
result = g1_posterior_refit(draws["alpha"], draws["p"], alpha_ml=ml["alpha"], p_ml=ml["p"],
                            material=material, channel=channel)
print(f"ML point: {result['point']}", file=log)
with open(snakemake.output[0], "w") as fh:  # noqa: F821
    json.dump(result, fh, indent=1)
