"""Colour handling of the renders: exposure, tone mapping, sRGB encoding, CIELAB, CIEDE2000.

Conventions
-----------
* Render output is *linear* RGB radiance with sRGB / Rec. 709 primaries and D65 white
  (MERL's RGB channels are treated as such), shape ``(..., 3)``, in the radiance units of
  the lighting (see :mod:`sgdstat.render.lighting`).
* Display images are sRGB-encoded (IEC 61966-2-1 transfer curve) floats in ``[0, 1]``,
  shape ``(..., 3)``; these are what is saved as PNG and what colour differences are
  measured on, as in the "Lab difference" images of Bagher et al. (2012).
* All four renders of a comparison use one tone map with one exposure (chosen from the
  measured-data render), so differences come from the BRDFs only.

The tone map is the global operator of Reinhard et al. (2002), eq. 3, applied to
luminance so that hue is kept: ``Y_d = Y / (1 + Y)`` for the exposed luminance ``Y``,
and every channel is scaled by ``Y_d / Y``; channels above 1 after that are clipped.
CIELAB and CIEDE2000 come from :mod:`skimage.color` (``rgb2lab`` with D65 / 2 degree
observer, ``deltaE_ciede2000`` with ``kL = kC = kH = 1``; Sharma, Wu & Dalal 2005).
"""

from __future__ import annotations

import numpy as np
from skimage import color as skcolor

__all__ = [
    "SRGB_LUMINANCE",
    "luminance",
    "srgb_encode",
    "srgb_decode",
    "reinhard_exposure",
    "tonemap",
    "to_display",
    "rgb_to_lab",
    "delta_e_ciede2000",
]

#: Rec. 709 / sRGB luminance weights of linear R, G, B (Y row of the RGB -> XYZ matrix).
SRGB_LUMINANCE = np.array([0.2126, 0.7152, 0.0722])

_TONEMAPS = ("reinhard", "clip")


def luminance(rgb):
    """Relative luminance of linear sRGB values.

    Parameters
    ----------
    rgb : array_like, shape (..., 3)
        Linear RGB.

    Returns
    -------
    Y : ndarray, shape (...)
        ``0.2126 R + 0.7152 G + 0.0722 B``.
    """
    return np.asarray(rgb, dtype=float) @ SRGB_LUMINANCE


def srgb_encode(linear):
    """sRGB transfer curve (IEC 61966-2-1) of linear values clipped to ``[0, 1]``.

    Parameters
    ----------
    linear : array_like, any shape
        Linear values; values outside ``[0, 1]`` are clipped first.

    Returns
    -------
    encoded : ndarray, same shape
        ``12.92 x`` for ``x <= 0.0031308``, else ``1.055 x**(1/2.4) - 0.055``.
    """
    x = np.clip(np.asarray(linear, dtype=float), 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)


def srgb_decode(encoded):
    """Inverse of :func:`srgb_encode` on ``[0, 1]``.

    Parameters
    ----------
    encoded : array_like, any shape
        sRGB-encoded values in ``[0, 1]`` (clipped).

    Returns
    -------
    linear : ndarray, same shape
    """
    v = np.clip(np.asarray(encoded, dtype=float), 0.0, 1.0)
    return np.where(v <= 0.04045, v / 12.92, np.power((v + 0.055) / 1.055, 2.4))


def reinhard_exposure(linear, mask=None, *, key=0.18, eps=1e-6):
    """Exposure that maps the log-average luminance of an image to ``key``.

    Reinhard et al. (2002), eq. 1-2: ``exposure = key / exp(mean(log(eps + Y)))`` over
    the pixels in ``mask``.

    Parameters
    ----------
    linear : array_like, shape (H, W, 3)
        Linear RGB render (normally the measured-data render).
    mask : array_like of bool, shape (H, W), optional
        Pixels to average over (default: all pixels with finite values).
    key : float, optional
        Target log-average luminance after exposure (default 0.18, "middle grey").
    eps : float, optional
        Offset that keeps black pixels finite in the log.

    Returns
    -------
    exposure : float
        Multiplier for the linear radiance (units: inverse radiance units).

    Raises
    ------
    ValueError
        If no pixel is selected.
    """
    y = luminance(linear)
    sel = np.isfinite(y) if mask is None else (np.asarray(mask, dtype=bool) & np.isfinite(y))
    if not np.any(sel):
        raise ValueError("no pixels to compute an exposure from")
    log_avg = np.exp(np.mean(np.log(eps + np.maximum(y[sel], 0.0))))
    return float(key / log_avg)


def tonemap(linear, exposure, *, operator="reinhard"):
    """Linear radiance to linear display values in ``[0, 1]``.

    Parameters
    ----------
    linear : array_like, shape (..., 3)
        Linear RGB radiance (negative values are set to 0).
    exposure : float
        Multiplier applied before the operator (see :func:`reinhard_exposure`).
    operator : {"reinhard", "clip"}, optional
        ``"reinhard"``: luminance-based global Reinhard operator ``Y / (1 + Y)`` with
        channel ratios kept; ``"clip"``: exposure then clipping.

    Returns
    -------
    display_linear : ndarray, shape (..., 3)
        Linear display values in ``[0, 1]`` (apply :func:`srgb_encode` next).

    Raises
    ------
    ValueError
        For an unknown ``operator`` or a non-positive exposure.
    """
    if operator not in _TONEMAPS:
        raise ValueError(f"operator must be one of {_TONEMAPS}, got {operator!r}")
    if not exposure > 0:
        raise ValueError(f"exposure must be positive, got {exposure!r}")
    x = exposure * np.maximum(np.asarray(linear, dtype=float), 0.0)
    if operator == "reinhard":
        y = luminance(x)[..., None]
        scale = np.where(y > 0, 1.0 / (1.0 + y), 1.0)
        x = x * scale
    return np.clip(x, 0.0, 1.0)


def to_display(linear, exposure, *, operator="reinhard"):
    """Tone map and sRGB-encode a linear render.

    Parameters
    ----------
    linear : array_like, shape (..., 3)
        Linear RGB radiance.
    exposure : float
        Exposure multiplier (the same for every image of a comparison).
    operator : {"reinhard", "clip"}, optional
        Tone-mapping operator (see :func:`tonemap`).

    Returns
    -------
    srgb : ndarray, shape (..., 3)
        sRGB-encoded display values in ``[0, 1]``.
    """
    return srgb_encode(tonemap(linear, exposure, operator=operator))


def rgb_to_lab(srgb):
    """CIELAB (D65, 2 degree observer) of sRGB-encoded display values.

    Parameters
    ----------
    srgb : array_like, shape (..., 3)
        sRGB-encoded values in ``[0, 1]``.

    Returns
    -------
    lab : ndarray, shape (..., 3)
        ``L*`` in ``[0, 100]``, ``a*``, ``b*``.
    """
    return skcolor.rgb2lab(np.clip(np.asarray(srgb, dtype=float), 0.0, 1.0), channel_axis=-1)


def delta_e_ciede2000(lab1, lab2):
    """CIEDE2000 colour difference (``kL = kC = kH = 1``) between CIELAB arrays.

    Thin wrapper of :func:`skimage.color.deltaE_ciede2000` (Sharma, Wu & Dalal, 2005).

    Parameters
    ----------
    lab1, lab2 : array_like, shape (..., 3)
        CIELAB colours, broadcastable.

    Returns
    -------
    delta_e : ndarray, shape (...)
        Non-negative colour differences.
    """
    lab1 = np.asarray(lab1, dtype=float)
    lab2 = np.asarray(lab2, dtype=float)
    lab1, lab2 = np.broadcast_arrays(lab1, lab2)
    return skcolor.deltaE_ciede2000(lab1, lab2, channel_axis=-1)
