"""Measured-BRDF lookup for rendering: trilinear interpolation on the MERL grid.

The table is what :func:`sgdstat.data.merl_io.read_merl` returns: shape
``(3, n_theta_h, n_theta_d, n_phi_d)``, BRDF in 1/sr, negative entries invalid. Bin
``(i, j, k)`` is sampled at ``theta_h = (i / n_h)**2 pi/2``, ``theta_d = j pi / (2 n_d)``,
``phi_d = k pi / n_phi`` (see :mod:`sgdstat.data.merl_io`), so the continuous *bin
coordinates* of an angle triple are the standard MERL index maps before their floor::

    x_h = sqrt(theta_h / (pi/2)) n_h
    x_d = theta_d / (pi/2) n_d
    x_phi = (phi_d mod pi) / pi n_phi

The lookup is trilinear in ``(x_h, x_d, x_phi)``: the eight bins around the point are
weighted by the products of ``1 - frac`` / ``frac``. ``x_h`` and ``x_d`` are clamped to
``[0, n - 1]`` (no extrapolation past the last bins); ``x_phi`` is periodic with period
``n_phi`` because ``phi_d`` and ``phi_d + pi`` are the same configuration (reciprocity),
so bin ``n_phi - 1`` interpolates with bin 0. At bin positions the lookup returns the
stored values, and its floor matches :func:`sgdstat.data.merl_io.angles_to_bins`.

Invalid bins (negative values) get weight 0 and the remaining weights are renormalised
(per channel). Where all eight neighbours of a channel are invalid the value is 0 and the
returned ``valid`` flag is False; directions below the horizon (``cos theta_i <= 0`` or
``cos theta_o <= 0``) also give 0.
"""

from __future__ import annotations

import numpy as np

from sgdstat.geometry import half_diff_above

__all__ = ["MerlTable", "bin_coordinates"]


def bin_coordinates(theta_h, theta_d, phi_d, dims):
    """Continuous MERL bin coordinates of Rusinkiewicz angles.

    Parameters
    ----------
    theta_h, theta_d, phi_d : array_like, broadcastable, radians
    dims : tuple of int
        ``(n_theta_h, n_theta_d, n_phi_d)``.

    Returns
    -------
    x_h, x_d, x_phi : ndarray, the broadcast shape
        ``x_h`` and ``x_d`` clamped to ``[0, n - 1]``, ``x_phi`` in ``[0, n_phi)``.
    """
    nth, ntd, npd = dims
    theta_h, theta_d, phi_d = np.broadcast_arrays(
        np.asarray(theta_h, float), np.asarray(theta_d, float), np.asarray(phi_d, float)
    )
    x_h = np.sqrt(np.maximum(theta_h, 0.0) / (np.pi / 2)) * nth
    x_d = np.maximum(theta_d, 0.0) / (np.pi / 2) * ntd
    x_p = np.mod(phi_d, np.pi) / np.pi * npd
    x_p = np.where(x_p >= npd, 0.0, x_p)  # mod can round up to exactly pi
    return np.clip(x_h, 0.0, nth - 1), np.clip(x_d, 0.0, ntd - 1), x_p


class MerlTable:
    """Trilinearly interpolated MERL-format BRDF.

    Parameters
    ----------
    values : array_like, shape (3, n_theta_h, n_theta_d, n_phi_d)
        BRDF in 1/sr (as returned by :func:`sgdstat.data.merl_io.read_merl`), negative = invalid.

    Attributes
    ----------
    dims : tuple of int
        ``(n_theta_h, n_theta_d, n_phi_d)``.

    Raises
    ------
    ValueError
        If ``values`` does not have 3 channels and 3 grid axes, or has non-finite entries.
    """

    def __init__(self, values):
        v = np.asarray(values, dtype=float)
        if v.ndim != 4 or v.shape[0] != 3:
            raise ValueError(f"values must have shape (3, n_h, n_d, n_phi), got {v.shape}")
        if not np.all(np.isfinite(v)):
            raise ValueError("values must be finite (invalid bins are negative)")
        self.dims = tuple(int(d) for d in v.shape[1:])
        # grid-major, channel-last copy so that one gather returns the three channels
        rgb = np.ascontiguousarray(np.moveaxis(v, 0, -1).reshape(-1, 3))
        valid = rgb >= 0
        self._values = np.ascontiguousarray(np.where(valid, rgb, 0.0))
        self._valid = np.ascontiguousarray(valid, dtype=float)
        # cells (named by their lower corner) whose eight corners are valid in every channel
        # take the plain trilinear path; the others renormalise over their valid corners
        ok = valid.all(axis=1).reshape(self.dims)
        nxt_h = np.minimum(np.arange(self.dims[0]) + 1, self.dims[0] - 1)
        nxt_d = np.minimum(np.arange(self.dims[1]) + 1, self.dims[1] - 1)
        ok = ok & ok[nxt_h]
        ok = ok & ok[:, nxt_d]
        ok = ok & np.roll(ok, -1, axis=2)
        self._cell_ok = ok.reshape(-1)

    def lookup(self, theta_h, theta_d, phi_d):
        """Interpolated BRDF at Rusinkiewicz angles.

        Parameters
        ----------
        theta_h, theta_d, phi_d : array_like, broadcastable shape S, radians

        Returns
        -------
        f : ndarray, shape S + (3,)
            BRDF in 1/sr (0 where no neighbouring bin is valid).
        valid : ndarray of bool, shape S + (3,)
            False where all eight neighbouring bins of that channel are invalid.
        """
        nth, ntd, npd = self.dims
        x_h, x_d, x_p = bin_coordinates(theta_h, theta_d, phi_d, self.dims)
        i0 = np.minimum(np.floor(x_h).astype(np.int64), nth - 1)
        j0 = np.minimum(np.floor(x_d).astype(np.int64), ntd - 1)
        k0 = np.minimum(np.floor(x_p).astype(np.int64), npd - 1)
        fh, fd, fp = (np.ravel(f) for f in (x_h - i0, x_d - j0, x_p - k0))
        itype = np.int32 if nth * ntd * npd < 2**31 else np.int64
        i0, j0, k0 = (np.ravel(a).astype(itype) for a in (i0, j0, k0))
        base = (i0 * ntd + j0) * npd
        step_h = (i0 < nth - 1) * itype(ntd * npd)
        step_d = (j0 < ntd - 1) * itype(npd)
        k1 = np.where(k0 < npd - 1, k0 + 1, 0)
        rows = [base, base + step_d, base + step_h, base + step_h + step_d]
        w_hd = [(1.0 - fh) * (1.0 - fd), (1.0 - fh) * fd, fh * (1.0 - fd), fh * fd]
        corners = [
            (row + kk, w * wp)
            for row, w in zip(rows, w_hd, strict=True)
            for kk, wp in ((k0, 1.0 - fp), (k1, fp))
        ]
        f = np.zeros((base.size, 3))
        for row, w in corners:
            f += w[:, None] * np.take(self._values, row, axis=0)
        ok = np.ones((base.size, 3), dtype=bool)
        bad = np.flatnonzero(~np.take(self._cell_ok, base + k0))
        if bad.size:
            wsum = np.zeros((bad.size, 3))
            acc = np.zeros((bad.size, 3))
            for row, w in corners:
                wv = w[bad, None] * np.take(self._valid, row[bad], axis=0)
                acc += wv * np.take(self._values, row[bad], axis=0)
                wsum += wv
            ok[bad] = wsum > 0
            f[bad] = np.where(ok[bad], acc / np.where(ok[bad], wsum, 1.0), 0.0)
        shape = x_h.shape + (3,)
        return f.reshape(shape), ok.reshape(shape)

    def __call__(self, wi, wo):
        """Interpolated BRDF of direction pairs in the local frame (normal ``(0, 0, 1)``).

        Parameters
        ----------
        wi, wo : array_like, shape (..., 3)
            Unit incoming and outgoing directions (broadcastable).

        Returns
        -------
        f : ndarray, shape (..., 3)
            BRDF in 1/sr; 0 below the horizon and where no neighbouring bin is valid.
        """
        return self.at_angles(*half_diff_above(wi, wo))

    def at_angles(self, above, theta_h, theta_d, phi_d):
        """:meth:`__call__` from the angles of :func:`~sgdstat.geometry.half_diff_above`."""
        f, _ = self.lookup(theta_h, theta_d, phi_d)
        return np.where(above[..., None], f, 0.0)
