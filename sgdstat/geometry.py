"""Rusinkiewicz half/difference angles and the directions they stand for.

Convention (MERL ``BRDFRead.cpp``, Rusinkiewicz 1998): local frame with normal
``n = (0, 0, 1)``, tangent ``x`` and binormal ``y``. For an incoming direction ``i``
and outgoing direction ``o``, the half vector is ``h = (i + o) / |i + o|`` with polar
angles ``(theta_h, phi_h)``; the difference vector ``d`` is ``i`` rotated by
``-phi_h`` about ``n`` and then by ``-theta_h`` about ``y``, with polar angles
``(theta_d, phi_d)``. Conversely ``i = R_n(phi_h) R_y(theta_h) d`` and
``o = 2 (i . h) h - i``. Isotropic BRDFs do not depend on ``phi_h``.

From these, in closed form::

    cos theta_i = cos theta_d cos theta_h - sin theta_d cos phi_d sin theta_h
    cos theta_o = cos theta_d cos theta_h + sin theta_d cos phi_d sin theta_h

Angles in radians; directions are unit 3-vectors on the last axis. Polar angles are
computed with ``arctan2`` so they keep full precision near 0 and pi.
"""

from __future__ import annotations

import numpy as np

from sgdstat.backend import NUMPY

__all__ = [
    "cos_theta_io",
    "dirs_from_half_diff",
    "half_diff_above",
    "half_diff_from_dirs",
    "spherical_to_dir",
]


def spherical_to_dir(theta, phi):
    """Unit vector with polar angle ``theta`` and azimuth ``phi``.

    Parameters
    ----------
    theta, phi : array_like
        Radians, broadcastable shapes ``S``.

    Returns
    -------
    ndarray, shape ``S + (3,)``
    """
    theta, phi = np.broadcast_arrays(np.asarray(theta, float), np.asarray(phi, float))
    st = np.sin(theta)
    return np.stack([st * np.cos(phi), st * np.sin(phi), np.cos(theta)], axis=-1)


def _polar(v):
    """Polar angle and azimuth of (not necessarily unit) vectors ``v[..., 3]``."""
    rxy = np.hypot(v[..., 0], v[..., 1])
    return np.arctan2(rxy, v[..., 2]), np.arctan2(v[..., 1], v[..., 0])


def _rotate_z(v, angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.stack(
        [c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1], v[..., 2]], axis=-1
    )


def _rotate_y(v, angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.stack(
        [c * v[..., 0] + s * v[..., 2], v[..., 1], c * v[..., 2] - s * v[..., 0]], axis=-1
    )


def half_diff_from_dirs(wi, wo):
    """Rusinkiewicz angles of direction pairs.

    Parameters
    ----------
    wi, wo : array_like, shape ``(..., 3)``
        Unit incoming and outgoing directions (broadcastable). ``wi + wo`` must not
        vanish (it does not for two directions in the upper hemisphere).

    Returns
    -------
    theta_h, theta_d, phi_d, phi_h : ndarray, shape ``(...)``
        ``theta_h`` in [0, pi], ``theta_d`` in [0, pi], ``phi_d`` and ``phi_h`` in
        (-pi, pi]. MERL tables fold ``phi_d`` into [0, pi) by reciprocity
        (``phi_d -> phi_d + pi`` for negative values); this function does not.
    """
    wi = np.asarray(wi, float)
    wo = np.asarray(wo, float)
    h = wi + wo
    h = h / np.linalg.norm(h, axis=-1, keepdims=True)
    theta_h, phi_h = _polar(h)
    d = _rotate_y(_rotate_z(wi, -phi_h), -theta_h)
    theta_d, phi_d = _polar(d)
    return theta_h, theta_d, phi_d, phi_h


def half_diff_above(wi, wo):
    """Rusinkiewicz angles of direction pairs, with pairs below the horizon masked.

    Pairs where ``wi`` or ``wo`` is at or below the horizon get the angles of the normal
    pair (so ``wi + wo`` never vanishes); callers zero their values with ``above``.

    Parameters
    ----------
    wi, wo : array_like, shape ``(..., 3)``
        Unit incoming and outgoing directions (broadcastable).

    Returns
    -------
    above : ndarray of bool, shape ``(...)``
        ``wi_z > 0`` and ``wo_z > 0``.
    theta_h, theta_d, phi_d : ndarray, shape ``(...)``
        As :func:`half_diff_from_dirs`.
    """
    wi = np.asarray(wi, float)
    wo = np.asarray(wo, float)
    above = (wi[..., 2] > 0) & (wo[..., 2] > 0)
    up = np.array([0.0, 0.0, 1.0])
    theta_h, theta_d, phi_d, _ = half_diff_from_dirs(
        np.where(above[..., None], wi, up), np.where(above[..., None], wo, up)
    )
    return above, theta_h, theta_d, phi_d


def dirs_from_half_diff(theta_h, theta_d, phi_d, phi_h=0.0):
    """Incoming and outgoing unit directions from Rusinkiewicz angles.

    Parameters
    ----------
    theta_h, theta_d, phi_d : array_like
        Radians, broadcastable shapes ``S``.
    phi_h : array_like, optional
        Azimuth of the half vector, radians (default 0, the isotropic slice).

    Returns
    -------
    wi, wo : ndarray, shape ``S + (3,)``
        Unit vectors; ``o = 2 (i . h) h - i``.
    """
    theta_h, theta_d, phi_d, phi_h = np.broadcast_arrays(
        *(np.asarray(a, float) for a in (theta_h, theta_d, phi_d, phi_h))
    )
    d = spherical_to_dir(theta_d, phi_d)
    wi = _rotate_z(_rotate_y(d, theta_h), phi_h)
    h = spherical_to_dir(theta_h, phi_h)
    wo = 2.0 * np.sum(wi * h, axis=-1, keepdims=True) * h - wi
    return wi, wo


def cos_theta_io(theta_h, theta_d, phi_d, xp=NUMPY):
    """``cos theta_i`` and ``cos theta_o`` directly from Rusinkiewicz angles.

    Parameters
    ----------
    theta_h, theta_d, phi_d : array_like or symbols
        Radians, broadcastable shapes ``S``.
    xp : Namespace, optional
        Array namespace (``NUMPY`` or ``CASADI``).

    Returns
    -------
    cos_i, cos_o : array_like, shape ``S``
        ``cos_d cos_h -/+ sin_d cos(phi_d) sin_h``; independent of ``phi_h``.
    """
    a = xp.cos(theta_d) * xp.cos(theta_h)
    b = xp.sin(theta_d) * xp.cos(phi_d) * xp.sin(theta_h)
    return a - b, a + b
