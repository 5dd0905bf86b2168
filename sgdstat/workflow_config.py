"""Translate sections of the workflow configuration (``config/config.yaml``) into the
arguments of library functions, so workflow scripts stay thin and the mapping is tested.
"""

from __future__ import annotations

from collections.abc import Mapping

from sgdstat.synth import NoiseModel

__all__ = ["noise_model", "log_to_file"]


def noise_model(synthetic: Mapping) -> NoiseModel:
    """The :class:`~sgdstat.synth.NoiseModel` of a ``synthetic`` config section (validated
    against the schema, which supplies every default)."""
    corr = float(synthetic["corr_length"])
    kind = synthetic["noise"]
    return NoiseModel(
        kind=kind,
        sigma=float(synthetic["sigma"]),
        dof=float(synthetic["dof"]) if kind == "student-t" else None,
        corr_length=corr if corr > 0 else None,
        corr_sigma=float(synthetic["corr_sigma"]),
        dropout=float(synthetic["dropout"]),
    )


def log_to_file(path):
    """Send this process's messages to the rule's log file: the ``sgdstat`` loggers' records
    (progress at INFO, :func:`sgdstat.log.configure`) and stderr (warnings, tracebacks).

    Returns the open file (line-buffered), for the script's own lines.
    """
    import sys

    from sgdstat.log import configure

    handle = open(path, "w", buffering=1)  # noqa: SIM115 - lives as long as the job
    sys.stderr = handle
    configure(handle)
    return handle
