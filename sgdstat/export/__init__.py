"""Exports of fitted materials for rendering and analysis tools, one module per format.

* :mod:`sgdstat.export.bbm` - SGD fits as ``Bagher`` lines of the BRDF benchmark bbm's
  ``.fit`` format;
* :mod:`sgdstat.export.mitsuba` - Beckmann and GGX fits as Mitsuba 3 BSDFs (XML);
* :mod:`sgdstat.export.mitsuba_sgd` - a Mitsuba 3 Python BSDF plugin of the SGD fit
  (imported on its own: it needs Mitsuba 3);
* :mod:`sgdstat.export.idata` - the posterior of a material's three channels as one ArviZ
  InferenceData with observed data, pointwise log-likelihood, predictive and prior draws;
* :mod:`sgdstat.export.files` - the file-level functions of ``sgdstat export`` and the
  workflow's ``export_*`` rules.
"""

from sgdstat.export.bbm import bagher_inputs, bagher_line, parse_bagher_line, write_fit_file
from sgdstat.export.files import export_bbm, export_idata, export_mitsuba
from sgdstat.export.idata import material_inference_data, sampler_subsample, write_inference_data
from sgdstat.export.mitsuba import mitsuba_params, mitsuba_xml

__all__ = [
    "bagher_inputs",
    "bagher_line",
    "parse_bagher_line",
    "write_fit_file",
    "mitsuba_params",
    "mitsuba_xml",
    "material_inference_data",
    "sampler_subsample",
    "write_inference_data",
    "export_bbm",
    "export_mitsuba",
    "export_idata",
]
