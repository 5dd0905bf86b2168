"""Reading and writing MERL measured-BRDF ``.binary`` files, and the MERL bin <-> angle map.

File layout (Matusik et al. 2003, ``BRDFRead.cpp``), little-endian:

* header: three ``int32`` dims ``(n_theta_h, n_theta_d, n_phi_d)``, standard ``(90, 90, 180)``;
* payload: ``3 * n`` ``float64`` values (``n`` = product of the dims), channel-major
  (red, green, blue), each channel in C order ``[theta_h][theta_d][phi_d]``.

A stored value times the channel scale (:data:`MERL_SCALE`: red 1/1500, green 1.15/1500,
blue 1.66/1500) is the BRDF in 1/sr. Stored negative values mark invalid samples (MERL and
the NBRDF converter use -1 for directions below the horizon).

Bin ``(i, j, k)`` is sampled at the lower edge of its cell, in radians:
``theta_h = (i / n_theta_h)**2 * pi/2``, ``theta_d = j * pi / (2 n_theta_d)``,
``phi_d = k * pi / n_phi_d`` (``phi_d`` folded to ``[0, pi)`` by reciprocity). Any
consistent dims are accepted (reduced grids use the same formulas).

Every malformed file raises :class:`MerlFormatError`, whose message names the file and what
is wrong with it.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

__all__ = [
    "MERL_DIMS",
    "MERL_SCALE",
    "INVALID_STORED",
    "HEADER_BYTES",
    "MerlFormatError",
    "read_merl_dims",
    "read_merl",
    "write_merl",
    "bin_angles",
    "bin_edges",
    "angles_to_bins",
]

MERL_DIMS: tuple[int, int, int] = (90, 90, 180)
"""Standard MERL grid ``(n_theta_h, n_theta_d, n_phi_d)``."""

MERL_SCALE = np.array([1.0 / 1500.0, 1.15 / 1500.0, 1.66 / 1500.0])
"""Per-channel factor, shape (3,): stored value * scale = BRDF in 1/sr."""

INVALID_STORED = -1.0
"""Stored value written for invalid samples (any negative stored value reads as invalid)."""

HEADER_BYTES = 12
"""Size of the header: three little-endian int32."""

_VALUE_DTYPE = np.dtype("<f8")
_DIM_DTYPE = np.dtype("<i4")
_MAX_BYTES = np.iinfo(np.int64).max


class MerlFormatError(ValueError):
    """A file is not a well-formed MERL ``.binary`` file (the message names file and fault)."""


def _check_dims(path, dims, where: str) -> tuple[int, int, int]:
    """Validate three dims (from ``where``); return them as Python ints."""
    dims = tuple(int(d) for d in dims)
    if min(dims) <= 0:
        raise MerlFormatError(f"{path}: non-positive dims {dims} in the {where}")
    n_bytes = HEADER_BYTES + 3 * dims[0] * dims[1] * dims[2] * _VALUE_DTYPE.itemsize
    if n_bytes > _MAX_BYTES:
        raise MerlFormatError(
            f"{path}: dims {dims} in the {where} overflow: the payload would need {n_bytes} "
            f"bytes (more than int64 can address); not a MERL file?"
        )
    return dims  # type: ignore[return-value]


def read_merl_dims(path: str | os.PathLike) -> tuple[int, int, int]:
    """Read and validate the header of a MERL file against the file size.

    Parameters
    ----------
    path : str or path-like
        The ``.binary`` file.

    Returns
    -------
    tuple of int
        ``(n_theta_h, n_theta_d, n_phi_d)``.

    Raises
    ------
    MerlFormatError
        Empty file, file shorter than the header, non-positive or overflowing dims, or a
        file size that differs from ``12 + 24 * n`` bytes.
    FileNotFoundError
        If ``path`` does not exist.
    """
    path = Path(path)
    size = path.stat().st_size
    if size == 0:
        raise MerlFormatError(f"{path}: empty file, not a MERL .binary file")
    if size < HEADER_BYTES:
        raise MerlFormatError(
            f"{path}: {size} bytes, shorter than the {HEADER_BYTES}-byte header; "
            f"not a MERL .binary file"
        )
    with open(path, "rb") as fh:
        dims = _check_dims(path, np.frombuffer(fh.read(HEADER_BYTES), dtype=_DIM_DTYPE), "header")
    expected = HEADER_BYTES + 3 * dims[0] * dims[1] * dims[2] * _VALUE_DTYPE.itemsize
    if size != expected:
        what = "shorter" if size < expected else "longer"
        raise MerlFormatError(
            f"{path}: file is {what} than its header implies: {size} bytes, header dims "
            f"{dims} need {expected} bytes (truncated, padded or not a MERL file)"
        )
    return dims


def read_merl(path: str | os.PathLike, *, scaled: bool = True) -> np.ndarray:
    """Read a MERL ``.binary`` file with strict validation.

    The payload is read with one ``np.fromfile`` call and scaled in place, so the peak
    memory is about the file size plus an ``n``-byte mask.

    Parameters
    ----------
    path : str or path-like
        The ``.binary`` file.
    scaled : bool, default True
        If True return BRDF values in 1/sr (valid stored values * :data:`MERL_SCALE`;
        invalid, negative, stored values are returned unchanged); if False return the
        stored values exactly as in the file. ``write_merl(..., scaled=False)`` of the
        latter reproduces the file byte for byte; the scaled route ``stored * s / s``
        returns to the stored value only to within one or two ulp (``s`` is not a power
        of two).

    Returns
    -------
    ndarray, shape (3, n_theta_h, n_theta_d, n_phi_d), float64
        Channel-major values; invalid samples are negative.

    Raises
    ------
    MerlFormatError
        Any fault listed in :func:`read_merl_dims`, NaN or inf in the payload, or a channel
        whose samples are all invalid (negative).
    """
    path = Path(path)
    dims = read_merl_dims(path)
    n = dims[0] * dims[1] * dims[2]
    data = np.fromfile(path, dtype=_VALUE_DTYPE, count=3 * n, offset=HEADER_BYTES)
    if data.size != 3 * n:  # the file changed between the size check and the read
        raise MerlFormatError(f"{path}: read {data.size} values, header implies {3 * n}")
    data = data.reshape((3,) + dims)
    for c in range(3):
        channel = data[c]
        if not np.isfinite(channel).all():
            bad = np.count_nonzero(~np.isfinite(channel))
            first = np.unravel_index(np.flatnonzero(~np.isfinite(channel))[0], dims)
            raise MerlFormatError(
                f"{path}: {bad} non-finite (NaN or inf) values in channel {c} "
                f"(first at bin {tuple(int(x) for x in first)})"
            )
        if not (channel >= 0).any():
            raise MerlFormatError(f"{path}: channel {c} has no valid (non-negative) sample")
        if scaled:
            np.multiply(channel, MERL_SCALE[c], out=channel, where=channel >= 0)
    return data.astype(np.float64, copy=False)


def write_merl(path: str | os.PathLike, values: np.ndarray, *, scaled: bool = True) -> None:
    """Write a MERL ``.binary`` file (atomically: a temporary file is renamed into place).

    Parameters
    ----------
    path : str or path-like
        Destination file.
    values : array_like, shape (3, n_theta_h, n_theta_d, n_phi_d)
        BRDF values in 1/sr if ``scaled`` (divided by :data:`MERL_SCALE` before writing),
        else stored values written as they are. Negative values mark invalid samples and
        are written unchanged in both cases (as :func:`read_merl` returns them).
    scaled : bool, default True
        Whether ``values`` are BRDF values (True) or stored values (False).

    Raises
    ------
    ValueError
        If ``values`` has the wrong shape or an empty axis, or contains NaN/inf.
    """
    values = np.asarray(values, dtype=np.float64)
    if values.ndim != 4 or values.shape[0] != 3:
        raise ValueError(f"values must have shape (3, nth, ntd, npd), got {values.shape}")
    _check_dims(path, values.shape[1:], "array to write")
    if not np.isfinite(values).all():
        raise ValueError(f"{path}: refusing to write NaN or inf values")
    if scaled:
        stored = np.where(values < 0, values, values / MERL_SCALE[:, None, None, None])
    else:
        stored = values
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as fh:
        fh.write(np.asarray(values.shape[1:], dtype=_DIM_DTYPE).tobytes())
        np.ascontiguousarray(stored, dtype=_VALUE_DTYPE).tofile(fh)
    os.replace(tmp, path)


def bin_angles(dims: tuple[int, int, int] = MERL_DIMS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Angles of the MERL bins (lower cell edges), in radians.

    Parameters
    ----------
    dims : tuple of int, default (90, 90, 180)
        ``(n_theta_h, n_theta_d, n_phi_d)``.

    Returns
    -------
    theta_h : ndarray, shape (n_theta_h,)
        ``(i / n_theta_h)**2 * pi/2``.
    theta_d : ndarray, shape (n_theta_d,)
        ``j * pi / (2 n_theta_d)``.
    phi_d : ndarray, shape (n_phi_d,)
        ``k * pi / n_phi_d``.
    """
    nth, ntd, npd = dims
    theta_h = (np.arange(nth) / nth) ** 2 * (np.pi / 2)
    theta_d = np.arange(ntd) * (np.pi / (2 * ntd))
    phi_d = np.arange(npd) * (np.pi / npd)
    return theta_h, theta_d, phi_d


def bin_edges(dims: tuple[int, int, int] = MERL_DIMS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cell edges of the MERL bins, in radians: bin ``i`` covers ``[edges[i], edges[i+1])``.

    Parameters
    ----------
    dims : tuple of int, default (90, 90, 180)
        ``(n_theta_h, n_theta_d, n_phi_d)``.

    Returns
    -------
    theta_h, theta_d, phi_d : ndarray, shapes (n_theta_h + 1,), (n_theta_d + 1,), (n_phi_d + 1,)
        Edges; the first ones equal :func:`bin_angles`, the last are pi/2, pi/2, pi.
    """
    nth, ntd, npd = dims
    return (
        (np.arange(nth + 1) / nth) ** 2 * (np.pi / 2),
        np.arange(ntd + 1) * (np.pi / (2 * ntd)),
        np.arange(npd + 1) * (np.pi / npd),
    )


def angles_to_bins(
    theta_h, theta_d, phi_d, dims: tuple[int, int, int] = MERL_DIMS
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bin indices of Rusinkiewicz angles, as MERL's ``BRDFRead.cpp`` looks them up.

    The index is the floor of the inverse map, clipped to the grid; ``phi_d`` is folded to
    ``[0, pi)`` first (``phi_d`` and ``phi_d + pi`` share a bin by reciprocity).

    Parameters
    ----------
    theta_h, theta_d, phi_d : array_like, broadcastable, radians
        ``theta_h, theta_d`` in ``[0, pi/2]``; ``phi_d`` any real.
    dims : tuple of int, default (90, 90, 180)

    Returns
    -------
    i, j, k : ndarray of int64, the broadcast shape
    """
    nth, ntd, npd = dims
    theta_h, theta_d, phi_d = np.broadcast_arrays(
        np.asarray(theta_h, float), np.asarray(theta_d, float), np.asarray(phi_d, float)
    )
    i = np.floor(np.sqrt(np.maximum(theta_h, 0.0) / (np.pi / 2)) * nth)
    j = np.floor(theta_d / (np.pi / 2) * ntd)
    k = np.floor(np.mod(phi_d, np.pi) / np.pi * npd)
    return (
        np.clip(i, 0, nth - 1).astype(np.int64),
        np.clip(j, 0, ntd - 1).astype(np.int64),
        np.clip(k, 0, npd - 1).astype(np.int64),
    )
