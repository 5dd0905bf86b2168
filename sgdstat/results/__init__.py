"""The result files of the workflow and the command line, read and written in one place.

* :mod:`sgdstat.results.codec` - the JSON encoder (:func:`to_jsonable`), the decoder of
  its values (:func:`as_float`) and the checked reader/writer of JSON files;
* :mod:`sgdstat.results.files` - the fit file (:class:`FitFile`), the posterior
  ``summary.csv`` and ``diagnostics.json``, the metrics and G1 files, and the
  ``.../<material>/<channel>/<file>`` path convention;
* :mod:`sgdstat.results.join` - the maximum-likelihood point next to the posterior
  summary (:func:`ml_vs_posterior`), shared by the tables and the report.

File layouts: ``docs/outputs.md``.
"""

from sgdstat.results.codec import as_float, read_json, to_jsonable, write_json
from sgdstat.results.files import (
    FitFile,
    material_channel,
    read_diagnostics,
    read_g1,
    read_metrics,
    read_summary,
    write_diagnostics,
    write_g1,
    write_summary,
)
from sgdstat.results.join import ml_vs_posterior, with_derived

__all__ = [
    "to_jsonable",
    "as_float",
    "read_json",
    "write_json",
    "FitFile",
    "material_channel",
    "read_summary",
    "write_summary",
    "read_diagnostics",
    "write_diagnostics",
    "read_metrics",
    "read_g1",
    "write_g1",
    "ml_vs_posterior",
    "with_derived",
]
