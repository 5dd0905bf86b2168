"""Typed access to the result files (layouts in ``docs/outputs.md``).

* fit ``results/fits/{model}/{material}.json`` - :class:`FitFile`
  (:func:`sgdstat.pipeline.fit_material`);
* posterior ``results/posterior/{material}/{channel}/summary.csv`` (index ``parameter``,
  :data:`sgdstat.posterior.summary.TABLE_COLUMNS`) and ``diagnostics.json``
  (:meth:`sgdstat.posterior.sampler.PosteriorResult.report`);
* metrics ``results/metrics/{material}.json`` (:func:`sgdstat.evaluate.evaluate_material`);
* G1 ``results/g1/{material}/{channel}.json`` (:func:`sgdstat.g1fit.g1_posterior_refit`).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path

import pandas as pd

from sgdstat.data.reference import CHANNELS
from sgdstat.results.codec import as_float, read_json, write_json

__all__ = [
    "FitFile",
    "material_channel",
    "read_summary",
    "write_summary",
    "read_diagnostics",
    "write_diagnostics",
    "read_metrics",
    "read_g1",
    "write_g1",
]


class FitFile(Mapping):
    """One model's maximum-likelihood fits of one material's channels.

    A read-only mapping over the file's JSON object (``material``, ``model``, ``kind``,
    ``data``, ``channels``: channel name to ``FitResult.to_dict()`` plus ``warnings`` and,
    for a published material, ``objective_at_published``), so it goes wherever the plain
    object did, with typed accessors for what callers read.
    """

    def __init__(self, content: Mapping):
        self._content = content

    @classmethod
    def of(cls, fit: Mapping) -> FitFile:
        """``fit`` itself when it is a :class:`FitFile`, else a view of the mapping."""
        return fit if isinstance(fit, cls) else cls(fit)

    @classmethod
    def read(cls, path, *keys: str) -> FitFile:
        """Read a fit file that has ``keys`` (:func:`~sgdstat.results.codec.read_json`)."""
        return cls(read_json(path, *keys))

    def write(self, path) -> None:
        """Write the file (:func:`~sgdstat.results.codec.write_json`)."""
        write_json(self._content, path)

    def __getitem__(self, key):
        return self._content[key]

    def __iter__(self) -> Iterator:
        return iter(self._content)

    def __len__(self) -> int:
        return len(self._content)

    @property
    def material(self) -> str:
        return self._content["material"]

    @property
    def model(self) -> str:
        return self._content["model"]

    @property
    def kind(self) -> str:
        return self._content["kind"]

    @property
    def channels(self) -> list[str]:
        """The fitted channels, in file order."""
        return list(self._content.get("channels", {}))

    def entry(self, channel: str) -> dict:
        """The channel's fit (``FitResult.to_dict()`` and the extra keys above)."""
        return self._content["channels"][channel]

    def params(self, channel: str, names: Iterable[str] | None = None) -> dict[str, float]:
        """The channel's maximum-likelihood parameters as floats (:func:`as_float`).

        Parameters
        ----------
        channel : str
        names : iterable of str, optional
            The parameters wanted (default all: model and noise); a missing one raises
            ``KeyError``.
        """
        params = self.entry(channel)["params"]
        return {k: as_float(params[k]) for k in (params if names is None else names)}


def material_channel(path) -> tuple[str, str]:
    """``(material, channel)`` of ``.../{material}/{channel}/<file>``."""
    parts = Path(path).parts
    if len(parts) < 3 or parts[-2] not in CHANNELS:
        raise ValueError(f"{path}: expected a path .../<material>/<channel>/<file> with "
                         f"channel in {CHANNELS}")
    return parts[-3], parts[-2]


def read_summary(path) -> pd.DataFrame:
    """A posterior ``summary.csv``: one row per quantity (index ``parameter``)."""
    return pd.read_csv(path, index_col="parameter")


def write_summary(table: pd.DataFrame, path) -> None:
    """Write a posterior summary table (:attr:`PosteriorResult.table`) as ``summary.csv``."""
    table.to_csv(path, index_label="parameter")


def read_diagnostics(path) -> dict:
    """A posterior ``diagnostics.json``."""
    return read_json(path)


def write_diagnostics(report: Mapping, path) -> None:
    """Write :meth:`PosteriorResult.report` as ``diagnostics.json``."""
    write_json(report, path)


def read_metrics(path) -> dict:
    """A metrics file (``material``, ``published``, ``channels``)."""
    return read_json(path)


def read_g1(path) -> dict:
    """A G1 refit file (``material``, ``channel``, ``point``, ``intervals``, ``band``)."""
    return read_json(path)


def write_g1(record: Mapping, path) -> None:
    """Write :func:`sgdstat.g1fit.g1_posterior_refit`'s record as a G1 refit file."""
    write_json(record, path)
