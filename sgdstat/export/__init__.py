"""Exports of fitted materials for rendering and analysis tools, one module per format.

* :mod:`sgdstat.export.bbm` - SGD fits as ``Bagher`` lines of the BRDF benchmark bbm's
  ``.fit`` format;
* :mod:`sgdstat.export.mitsuba` - Beckmann and GGX fits as Mitsuba 3 BSDFs (XML).
"""

from sgdstat.export.bbm import bagher_inputs, bagher_line, parse_bagher_line, write_fit_file
from sgdstat.export.mitsuba import mitsuba_params, mitsuba_xml

__all__ = [
    "bagher_inputs",
    "bagher_line",
    "parse_bagher_line",
    "write_fit_file",
    "mitsuba_params",
    "mitsuba_xml",
]
