"""Snakemake script: read and validate one MERL file; write its summary (fails on bad input)."""

import json

from sgdstat.data.dataset import Material, channel_kwargs
from sgdstat.data.reference import CHANNELS
from sgdstat.workflow_config import log_to_file

log = log_to_file(snakemake.log[0])  # noqa: F821
material = Material.from_file(snakemake.input[0], name=snakemake.wildcards.material)  # noqa: F821
summary = material.summary()
kwargs = channel_kwargs(snakemake.params.data)  # noqa: F821
for channel in CHANNELS:
    summary["channels"][channel]["n_fit"] = len(material.channel(channel, **kwargs))
print(json.dumps(summary, indent=2), file=log)
with open(snakemake.output[0], "w") as fh:  # noqa: F821
    json.dump(summary, fh, indent=2)
