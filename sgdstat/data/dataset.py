"""One measured material and the per-channel samples a fit sees.

A :class:`Material` holds the three channel arrays of a MERL table (BRDF in 1/sr, shape
``(n_theta_h, n_theta_d, n_phi_d)``, invalid samples negative). :meth:`Material.channel`
turns one channel into :class:`ChannelData`: flat 1-D columns of the valid samples with
their Rusinkiewicz angles, ``cos theta_i``, ``cos theta_o`` (from
:func:`sgdstat.geometry.cos_theta_io`), value, weight, ``count`` and grid indices.

``count`` is how many raw samples a sample stands for (1 for raw data) and ``weight`` is
the weight of each of those raw samples, so a sum over the raw data is estimated by
``sum(count * weight * term)``. The reductions of :mod:`sgdstat.data.reductions`
(:func:`~sgdstat.data.reductions.subsample`, stratified and seeded;
:func:`~sgdstat.data.reductions.bin_average`, a coarser grid) set ``count`` so that a
likelihood built on reduced data stays scaled like one built on all raw samples.

Angles in radians, cuts given in degrees.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from sgdstat.config import DEFAULTS
from sgdstat.data.merl_io import angles_to_bins, bin_angles, bin_edges, read_merl
from sgdstat.data.reference import CHANNELS
from sgdstat.geometry import cos_theta_io

__all__ = [
    "HORIZON_EPS",
    "WEIGHTS",
    "channel_kwargs",
    "DEFAULT_CUTS",
    "DatasetError",
    "ChannelData",
    "Material",
    "channel_index",
    "horizon_mask",
    "bin_solid_angle",
]

HORIZON_EPS = 1e-10
"""A direction with ``cos theta <= HORIZON_EPS`` counts as at or below the horizon (the
same threshold as the NBRDF converter, so that directions exactly on the horizon, whose
cosine rounds to +-1e-17, are classified consistently)."""

WEIGHTS = ("uniform", "solid_angle")
"""Weighting schemes of :meth:`Material.channel`."""


def channel_kwargs(data: Mapping) -> dict:
    """Keyword arguments of :meth:`Material.channel` from a ``data`` config section.

    Keys left out take the schema's defaults (:data:`sgdstat.config.DEFAULTS`). A cut of
    90 degrees (or more), or None (as a fit file records it), means no cut, so the
    ``data`` a fit file records maps to itself.
    """
    def cut(key):
        value = data.get(key, DEFAULTS["data"][key])
        return None if value is None or float(value) >= 90.0 else float(value)

    return {
        "grazing_cut_deg": cut("grazing_cut_deg"),
        "theta_d_cut_deg": cut("theta_d_cut_deg"),
        "weights": data.get("weights", DEFAULTS["data"]["weights"]),
    }


DEFAULT_CUTS = channel_kwargs({})
"""The defaults of :meth:`Material.channel`, the schema's ``data`` section: a cut on
``theta_i`` and ``theta_o`` at 80 degrees (MERL data are least reliable near grazing: few
camera pixels per sample, large Fresnel and shadowing effects, and in the NBRDF-derived
stand-ins large network errors; a few grazing samples with huge values would otherwise
dominate a least-squares fit), no ``theta_d`` cut, uniform weights."""


class DatasetError(ValueError):
    """A channel cannot be turned into fit data (the message names material and channel)."""


def channel_index(channel: int | str) -> int:
    """Channel number 0, 1, 2 from an int or ``"red"``/``"green"``/``"blue"``.

    Raises
    ------
    ValueError
        For any other value.
    """
    if isinstance(channel, str) and channel in CHANNELS:
        return CHANNELS.index(channel)
    if isinstance(channel, (int, np.integer)) and 0 <= int(channel) < 3:
        return int(channel)
    raise ValueError(f"channel must be 0, 1, 2 or one of {CHANNELS}, got {channel!r}")


def horizon_mask(cos_i, cos_o) -> np.ndarray:
    """True where both directions are strictly above the horizon (``cos > HORIZON_EPS``)."""
    return (np.asarray(cos_i) > HORIZON_EPS) & (np.asarray(cos_o) > HORIZON_EPS)


def bin_solid_angle(dims: tuple[int, int, int]) -> np.ndarray:
    """Measure ``d omega_i d omega_o`` of each MERL bin, in sr^2.

    With ``d omega_i d omega_o = 4 cos theta_d sin theta_d sin theta_h d theta_h d phi_h
    d theta_d d phi_d`` (the map ``i -> o = 2 (i.h) h - i`` has Jacobian ``4 cos theta_d``,
    Walter et al. 2007, eq. 14), integrating ``phi_h`` over ``2 pi`` (isotropy) and counting
    both ``phi_d`` and ``phi_d + pi`` (the fold into ``[0, pi)``), bin ``(i, j, k)`` has
    measure ``8 pi dphi_d (cos th_i - cos th_{i+1}) (sin^2 td_{j+1} - sin^2 td_j)`` over its
    cell edges (:func:`sgdstat.data.merl_io.bin_edges`). The grid totals ``8 pi^2`` (all pairs
    whose half vector is in the upper hemisphere, including those below the horizon).

    Parameters
    ----------
    dims : tuple of int
        ``(n_theta_h, n_theta_d, n_phi_d)``.

    Returns
    -------
    ndarray, shape dims
    """
    eh, ed, ep = bin_edges(dims)
    m_h = np.cos(eh[:-1]) - np.cos(eh[1:])
    s2 = np.sin(ed) ** 2
    m_d = s2[1:] - s2[:-1]
    m_p = np.diff(ep)
    return 8.0 * np.pi * m_h[:, None, None] * m_d[None, :, None] * m_p[None, None, :]


_COLUMNS = ("theta_h", "theta_d", "phi_d", "cos_i", "cos_o", "value", "weight", "count")
_INDICES = ("i", "j", "k")


@dataclass(frozen=True, eq=False)
class ChannelData:
    """The samples of one channel a fit sees; all columns are 1-D arrays of length ``n``.

    Attributes
    ----------
    material : str
        Material name.
    channel : int
        0, 1, 2 = red, green, blue.
    dims : tuple of int
        The grid that ``i, j, k`` index (the file's, or a coarser one after
        :func:`~sgdstat.data.reductions.bin_average`).
    theta_h, theta_d, phi_d : ndarray, shape (n,), radians
        Rusinkiewicz angles of each sample (``phi_d`` in ``[0, pi)``).
    cos_i, cos_o : ndarray, shape (n,)
        Cosines of the incoming and outgoing polar angles (``> HORIZON_EPS`` for the
        samples of :meth:`Material.channel`; :func:`~.reductions.bin_average` recomputes
        them at the mean angles).
    value : ndarray, shape (n,), 1/sr
        Measured BRDF (non-negative, finite).
    weight : ndarray, shape (n,)
        Weight of each raw sample this sample stands for (1 for ``"uniform"``, sr^2 for
        ``"solid_angle"``).
    count : ndarray, shape (n,), float
        Number of raw samples this sample stands for (1 for raw data).
    i, j, k : ndarray of int64, shape (n,)
        Grid indices into ``dims`` (for residual maps and autocorrelations).
    """

    material: str
    channel: int
    dims: tuple[int, int, int]
    theta_h: np.ndarray = field(repr=False)
    theta_d: np.ndarray = field(repr=False)
    phi_d: np.ndarray = field(repr=False)
    cos_i: np.ndarray = field(repr=False)
    cos_o: np.ndarray = field(repr=False)
    value: np.ndarray = field(repr=False)
    weight: np.ndarray = field(repr=False)
    count: np.ndarray = field(repr=False)
    i: np.ndarray = field(repr=False)
    j: np.ndarray = field(repr=False)
    k: np.ndarray = field(repr=False)

    def __post_init__(self):
        n = len(self.value)
        for name in _COLUMNS + _INDICES:
            col = getattr(self, name)
            if col.ndim != 1 or len(col) != n:
                raise ValueError(
                    f"ChannelData column {name} has shape {col.shape}, expected ({n},)"
                )

    def __len__(self) -> int:
        return len(self.value)

    @property
    def channel_name(self) -> str:
        """``"red"``, ``"green"`` or ``"blue"``."""
        return CHANNELS[self.channel]

    @property
    def n_raw(self) -> float:
        """Number of raw samples represented, ``sum(count)``."""
        return float(self.count.sum())

    def take(self, index: np.ndarray, **replace) -> ChannelData:
        """A new ``ChannelData`` with the samples ``index`` (integer array or boolean mask).

        Keyword arguments replace whole columns (already indexed) or ``dims``.
        """
        kw = {f.name: getattr(self, f.name) for f in fields(self)}
        for name in _COLUMNS + _INDICES:
            kw[name] = kw[name][index]
        kw.update(replace)
        return ChannelData(**kw)


@dataclass(frozen=True, eq=False)
class Material:
    """One measured material: the three channel arrays of a MERL table.

    Attributes
    ----------
    name : str
        Material name (the file stem when read from a file).
    path : Path or None
        The file it was read from (None for in-memory data, e.g. synthetic).
    dims : tuple of int
        ``(n_theta_h, n_theta_d, n_phi_d)``.
    values : ndarray, shape (3, n_theta_h, n_theta_d, n_phi_d), 1/sr
        Red, green and blue BRDF tables; negative entries are invalid samples.
    """

    name: str
    path: Path | None
    dims: tuple[int, int, int]
    values: np.ndarray = field(repr=False)

    def __post_init__(self):
        if self.values.shape != (3, *self.dims):
            raise ValueError(f"values have shape {self.values.shape}, dims are {self.dims}")

    @classmethod
    def from_file(cls, path: str | os.PathLike, name: str | None = None) -> Material:
        """Read a MERL ``.binary`` file (see :func:`sgdstat.data.merl_io.read_merl`).

        Parameters
        ----------
        path : str or path-like
        name : str, optional
            Material name; default the file name without its extension.
        """
        path = Path(path)
        values = read_merl(path)
        return cls(name or path.stem, path, tuple(values.shape[1:]), values)

    def summary(self) -> dict:
        """Dims and per-channel statistics of the valid (non-negative) entries.

        Returns
        -------
        dict
            ``{"name", "path", "dims", "channels": {color: {"n_valid", "min", "max",
            "median"}}}``; statistics in 1/sr (None for a channel without valid entries).
        """
        channels = {}
        for c, color in enumerate(CHANNELS):
            v = self.values[c][self.values[c] >= 0]
            stats = (float(v.min()), float(v.max()), float(np.median(v))) if v.size else (None,) * 3
            channels[color] = dict(zip(("min", "max", "median"), stats, strict=True))
            channels[color]["n_valid"] = int(v.size)
        return {
            "name": self.name,
            "path": None if self.path is None else str(self.path),
            "dims": list(self.dims),
            "channels": channels,
        }

    def lookup(self, theta_h, theta_d, phi_d) -> np.ndarray:
        """Nearest-bin values at Rusinkiewicz angles, as MERL's ``BRDFRead.cpp`` looks up.

        Parameters
        ----------
        theta_h, theta_d, phi_d : array_like, broadcastable shapes ``S``, radians
            See :func:`sgdstat.data.merl_io.angles_to_bins` (``phi_d`` is folded to
            ``[0, pi)``).

        Returns
        -------
        ndarray, shape ``(3,) + S``, 1/sr
            NaN where the bin is invalid.
        """
        i, j, k = angles_to_bins(theta_h, theta_d, phi_d, self.dims)
        v = self.values[:, i, j, k]
        return np.where(v >= 0, v, np.nan)

    def channel(
        self,
        channel: int | str,
        *,
        grazing_cut_deg: float | None = DEFAULT_CUTS["grazing_cut_deg"],
        theta_d_cut_deg: float | None = DEFAULT_CUTS["theta_d_cut_deg"],
        weights: str = DEFAULT_CUTS["weights"],
    ) -> ChannelData:
        """Valid samples of one channel inside the cuts, as flat columns.

        Samples that are invalid in the file (negative), or whose incoming or outgoing
        direction is at or below the horizon (``cos <= HORIZON_EPS``), are always dropped.
        Like the horizon, the cuts are strict and samples on a cut (within
        ``HORIZON_EPS`` in cosine, resp. radians, as rounding leaves them) are dropped.

        Parameters
        ----------
        channel : int or str
            0/1/2 or ``"red"``/``"green"``/``"blue"``.
        grazing_cut_deg : float or None, default 80 (:data:`DEFAULT_CUTS`)
            Keep only ``theta_i < cut`` and ``theta_o < cut`` (degrees): grazing data are
            the least reliable. None keeps everything above the horizon.
        theta_d_cut_deg : float or None, default None
            Keep only ``theta_d < cut`` (degrees). Off by default; useful because the
            NBRDF stand-ins and the MERL gantry are both unreliable at ``theta_d > 85``
            deg, where Fresnel makes the values large.
        weights : {"uniform", "solid_angle"}, default "uniform"
            ``"uniform"``: every sample weighs 1, the usual least-squares choice on MERL
            data (each measured sample is one observation). ``"solid_angle"``: the
            measure ``d omega_i d omega_o`` of the sample's bin (:func:`bin_solid_angle`,
            sr^2), so sums approximate integrals over direction pairs and the
            quadratically refined specular bins do not dominate.

        Returns
        -------
        ChannelData
            ``count`` = 1 and ``(i, j, k)`` the file's grid indices, in C order.

        Raises
        ------
        DatasetError
            If the channel has a non-finite value, no valid sample inside the cuts, or only
            zeros there (the message names material and channel).
        """
        c = channel_index(channel)
        if weights not in WEIGHTS:
            raise ValueError(f"weights must be one of {WEIGHTS}, got {weights!r}")
        where = f"material {self.name!r}, channel {CHANNELS[c]}"
        table = self.values[c]
        finite = np.isfinite(table)
        if not finite.all():
            raise DatasetError(f"{where}: {np.count_nonzero(~finite)} non-finite values")

        th, td, pd = bin_angles(self.dims)
        cos_i, cos_o = cos_theta_io(th[:, None, None], td[None, :, None], pd[None, None, :])
        keep = (table >= 0) & horizon_mask(cos_i, cos_o)
        if grazing_cut_deg is not None:
            lim = np.cos(np.radians(grazing_cut_deg)) + HORIZON_EPS
            keep &= (cos_i > lim) & (cos_o > lim)
        if theta_d_cut_deg is not None:
            keep &= (td < np.radians(theta_d_cut_deg) - HORIZON_EPS)[None, :, None]
        cuts = f"grazing cut {grazing_cut_deg} deg, theta_d cut {theta_d_cut_deg} deg"
        if not keep.any():
            raise DatasetError(f"{where}: no valid sample inside the cuts ({cuts})")
        value = table[keep]
        if not value.any():
            raise DatasetError(f"{where}: all {value.size} valid samples are zero ({cuts})")

        i, j, k = np.nonzero(keep)
        if weights == "solid_angle":
            weight = bin_solid_angle(self.dims)[keep]
        else:
            weight = np.ones(value.size)
        return ChannelData(
            material=self.name,
            channel=c,
            dims=self.dims,
            theta_h=th[i],
            theta_d=td[j],
            phi_d=pd[k],
            cos_i=cos_i[keep],
            cos_o=cos_o[keep],
            value=value,
            weight=weight,
            count=np.ones(value.size),
            i=i.astype(np.int64),
            j=j.astype(np.int64),
            k=k.astype(np.int64),
        )
