"""Snakemake script: metrics of every fitted model (and the published SGD) of one material.

Inputs: ``input.data`` (MERL file), ``input.fits`` (fit JSON per model). Params: ``data``
(the config section the fits used). Output: ``results/metrics/{material}.json``
(:func:`sgdstat.evaluate.evaluate_material`; columns in ``docs/outputs.md``).
"""

from sgdstat.data.dataset import Material
from sgdstat.evaluate import evaluate_material
from sgdstat.results import FitFile, write_json
from sgdstat.workflow_config import log_to_file

log = log_to_file(snakemake.log[0])  # noqa: F821
material = Material.from_file(snakemake.input.data, name=snakemake.wildcards.material)  # noqa: F821
fits = {}
for path in snakemake.input.fits:  # noqa: F821
    fit = FitFile.read(path)
    fits[fit.model] = fit
result = evaluate_material(material, fits, data=snakemake.params.data)  # noqa: F821
for channel, entry in result["channels"].items():
    for model, m in entry["models"].items():
        print(f"{material.name} {channel} {model}: cbrt_rms {m['cbrt_rms']:.5g}, "
              f"BIC {m['bic']:.6g}", file=log)
write_json(result, snakemake.output[0])  # noqa: F821
