"""Beckmann and GGX fits as Mitsuba 3 BSDFs (XML scene description, ``<scene version="3.0.0">``).

Our model is ``rho_d / pi + rho_s / pi F(theta_d) D G1(theta_i) G1(theta_o) / (cos_i cos_o)``
(:mod:`sgdstat.models.cook_torrance`). Mitsuba 3's ``roughconductor`` is
``F_c D G1(theta_i) G1(theta_o) / (4 cos_i cos_o)`` times ``specular_reflectance``, with the
same ``D`` for ``distribution = beckmann`` (``alpha`` = our RMS slope ``m``) and ``ggx``
(``alpha`` = our ``alpha``), the same separable Smith ``G`` (exact for GGX; a rational
approximation within 0.35% for Beckmann) and, with ``material = none`` (``eta = 0, k = 1``),
``F_c = 1``. Its ``diffuse`` is ``reflectance / pi``. The exported BSDF is::

    blendbsdf(weight = w, diffuse(reflectance = rho_d / (1 - w)),
              roughconductor(material = none, alpha, specular_reflectance = S / w))

with, per channel, ``S = 4 rho_s F_avg / pi``, so that the blend is ``rho_d / pi`` plus our
specular lobe with ``F`` replaced by ``F_avg``. Two approximations remain:

* **Fresnel.** Mitsuba has no BSDF with the seed's ``F(theta_d) = F0 + (1 - F0)(1 -
  cos)**5 - F1 cos`` (:mod:`sgdstat.models.fresnel`), so ``F`` is replaced by its
  hemispherical average ``F_avg = 2 int_0^1 F(mu) mu dmu`` (the cosine-weighted mean over
  ``mu = cos theta_d``, as in Kulla & Conty 2017); a negative average is written as 0.
* **Roughness.** Mitsuba's ``alpha`` is one number, ours one per channel: the exported
  ``alpha`` is their luminance-weighted mean (:func:`sgdstat.render.color.luminance`).
  Mitsuba clamps ``alpha`` to at least ``1e-4``.

``blendbsdf`` mixes ``(1 - w) f_diffuse + w f_conductor``; ``w = S_max / (S_max +
rho_d_max)`` (the channel maxima) makes the largest written reflectance ``S_max +
rho_d_max``. Mitsuba's spectral variants reject RGB reflectances above 1, so a material
whose sum exceeds 1 (``rho_s`` up to 4 occurs) loads only in the RGB variants
(``scalar_rgb``, ``llvm_ad_rgb``).
"""

from __future__ import annotations

from collections.abc import Mapping
from xml.sax.saxutils import quoteattr

import numpy as np

from sgdstat.data.reference import CHANNELS

__all__ = ["mitsuba_models", "average_fresnel", "mitsuba_params", "mitsuba_xml"]


def mitsuba_models() -> dict[str, str]:
    """The registered models with a Mitsuba 3 microfacet distribution (``ModelSpec.mitsuba``),
    each with its roughness parameter (Mitsuba's ``alpha``), in registry order."""
    from sgdstat.models.registry import MODELS

    return {s.name: s.distribution.roughness_name for s in MODELS.values() if s.mitsuba}

_MU, _W = np.polynomial.legendre.leggauss(4)
_MU, _W = 0.5 * (_MU + 1.0), 0.5 * _W  # Gauss-Legendre on [0, 1], exact for F(mu) mu (degree 6)


def average_fresnel(F0, F1):
    """Hemispherical average ``2 int_0^1 F(mu) mu dmu`` of the seed's Fresnel term.

    Parameters
    ----------
    F0, F1 : float or array_like
        Fresnel parameters (dimensionless), broadcastable.

    Returns
    -------
    ndarray
        Broadcast shape of ``F0`` and ``F1``.
    """
    from sgdstat.models.fresnel import fresnel

    F0, F1 = np.asarray(F0, dtype=float)[..., None], np.asarray(F1, dtype=float)[..., None]
    return 2.0 * np.sum(fresnel(_MU, F0, F1) * _MU * _W, axis=-1)


def mitsuba_params(model: str, channels: Mapping[str, Mapping]) -> dict:
    """Mitsuba 3 parameters of the exported BSDF (see the module docstring).

    Parameters
    ----------
    model : str
        A model of :func:`mitsuba_models` (``beckmann``, ``ggx``).
    channels : mapping of channel name to mapping
        The fitted parameters of ``red, green, blue``: ``rho_d, rho_s, F0, F1`` and the
        model's roughness (``m`` or ``alpha``).

    Returns
    -------
    dict
        ``distribution`` (str), ``alpha`` (float), ``weight`` (float in [0, 1]),
        ``reflectance`` and ``specular_reflectance`` (3 floats each, red, green, blue).

    Raises
    ------
    ValueError
        For a model without a Mitsuba distribution or a missing channel.
    """
    from sgdstat.render.color import luminance

    models = mitsuba_models()
    if model not in models:
        raise ValueError(f"Mitsuba 3 has no {model!r} distribution; use one of {list(models)}")
    missing = [c for c in CHANNELS if c not in channels]
    if missing:
        raise ValueError(f"channels {missing} are missing")
    p = {k: np.array([float(channels[c][k]) for c in CHANNELS])
         for k in ("rho_d", "rho_s", "F0", "F1", models[model])}
    spec = np.maximum(4.0 * p["rho_s"] * average_fresnel(p["F0"], p["F1"]) / np.pi, 0.0)
    total = spec.max() + p["rho_d"].max()
    w = spec.max() / total if total > 0 else 0.5
    return {
        "distribution": model,
        "alpha": float(luminance(p[models[model]])),
        "weight": float(w),
        "reflectance": [float(v) for v in (p["rho_d"] / (1 - w) if w < 1 else np.zeros(3))],
        "specular_reflectance": [float(v) for v in (spec / w if w > 0 else np.zeros(3))],
    }


def _rgb(name, values) -> str:
    return f'<rgb name="{name}" value="{", ".join(repr(v) for v in values)}"/>'


def mitsuba_xml(material: str, model: str, channels: Mapping[str, Mapping]) -> str:
    """A Mitsuba 3 scene file holding the fitted BSDF of one material and model.

    The BSDF's ``id`` is ``<material>_<model>``: include the file in a scene
    (``<include filename="..."/>``) and use ``<ref id="..."/>`` in a shape.

    Parameters
    ----------
    material : str
    model : str
        As for :func:`mitsuba_params`.
    channels : mapping
        As for :func:`mitsuba_params`.

    Returns
    -------
    str
        The XML text (UTF-8, ends with a newline).
    """
    p = mitsuba_params(model, channels)
    ident = quoteattr(f"{material}_{model}")
    return "\n".join([
        '<?xml version="1.0" encoding="utf-8"?>',
        f"<!-- sgdstat: {material}, maximum-likelihood {model} fit. An approximation: one "
        "alpha for the three channels and a constant Fresnel factor (docs/outputs.md). -->",
        '<scene version="3.0.0">',
        f'    <bsdf type="blendbsdf" id={ident}>',
        f'        <float name="weight" value="{p["weight"]!r}"/>',
        '        <bsdf type="diffuse">',
        f'            {_rgb("reflectance", p["reflectance"])}',
        "        </bsdf>",
        '        <bsdf type="roughconductor">',
        '            <string name="material" value="none"/>',
        f'            <string name="distribution" value="{model}"/>',
        f'            <float name="alpha" value="{p["alpha"]!r}"/>',
        f'            {_rgb("specular_reflectance", p["specular_reflectance"])}',
        "        </bsdf>",
        "    </bsdf>",
        "</scene>",
        "",
    ])
