"""The published tables of Bagher, Soler & Holzschuch (EGSR 2012), shipped as package data.

``published_sgd()`` has one row per material and channel (300 rows) with columns
``material, channel, rho_d, rho_s, alpha, p, F0, F1, K, error, has_beckmann``;
``published_g1()`` has ``material, channel, lambda, c, k, theta0``. Channels are named
``red``, ``green``, ``blue``.
"""

from __future__ import annotations

from functools import lru_cache
from importlib import resources

import pandas as pd

from sgdstat.models.registry import get_model

__all__ = [
    "CHANNELS",
    "SGD_PARAMS",
    "published_sgd",
    "published_g1",
    "published_materials",
    "published_params",
]

CHANNELS = ("red", "green", "blue")
SGD_PARAMS = get_model("sgd").param_names
"""The published table's parameter columns: the SGD model's parameters."""


@lru_cache(maxsize=None)
def _read(name: str) -> pd.DataFrame:
    with resources.files("sgdstat.published").joinpath(name).open("r") as fh:
        return pd.read_csv(fh)


def published_sgd() -> pd.DataFrame:
    """The SGD fitted parameters and errors of the paper (a fresh copy, 300 rows)."""
    return _read("bagher2012_sgd.csv").copy()


def published_g1() -> pd.DataFrame:
    """The paper's shadowing approximation parameters (a fresh copy, 300 rows)."""
    return _read("bagher2012_g1.csv").copy()


def published_materials() -> list[str]:
    """Material names of the published table, in table order."""
    return list(dict.fromkeys(_read("bagher2012_sgd.csv")["material"]))


def published_params(material: str, channel: str | int) -> dict[str, float]:
    """Published SGD parameters for one material and channel.

    Parameters
    ----------
    material : str
        MERL material name, e.g. ``"alum-bronze"``.
    channel : str or int
        ``"red"``/``"green"``/``"blue"`` or 0/1/2.

    Raises
    ------
    KeyError
        If the material or channel is not in the table.
    """
    if isinstance(channel, int):
        channel = CHANNELS[channel]
    df = _read("bagher2012_sgd.csv")
    row = df[(df["material"] == material) & (df["channel"] == channel)]
    if row.empty:
        raise KeyError(f"material {material!r}, channel {channel!r} is not in the published table")
    return {k: float(row.iloc[0][k]) for k in SGD_PARAMS}
