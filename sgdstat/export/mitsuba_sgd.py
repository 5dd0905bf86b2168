"""A Mitsuba 3 Python BSDF plugin ``sgd``: the SGD Cook-Torrance model with the G1
approximation, for Mitsuba's RGB variants (needs the ``render`` extra).

It evaluates :data:`sgdstat.models.distributions.SGD_G1_APPROX` through
:func:`sgdstat.models.cook_torrance.brdf_at` with a Dr.Jit namespace, so the formulas
are this package's own (``sgd_D``, ``g1_approx``, the seed's Fresnel term), traced by
Dr.Jit. ``expm1`` and ``log1p`` are ``exp(x) - 1`` and ``log(1 + x)`` (Dr.Jit has
neither; float32 keeps G1 within about 1e-7 of the float64 value) and ``K`` is computed
in Python double precision per channel. Sampling is a mixture of cosine-weighted
directions and Beckmann visible normals with ``m = sqrt(alpha)`` (the SGD at ``p = 0``),
weighted by the luminance of ``rho_d`` and ``rho_s`` (each at least 10%).

Usage::

    import mitsuba as mi
    mi.set_variant("llvm_ad_rgb")
    from sgdstat.export.mitsuba_sgd import register, sgd_bsdf_dict
    register()
    bsdf = mi.load_dict(sgd_bsdf_dict(params, g1))   # per-channel fit and G1 point

Mitsuba's LLVM variants need an LLVM that compiles Dr.Jit's ``minimum``/``maximum``:
Debian 12's LLVM 14 and 15 abort (``Cannot select: fminimum``), ``libllvm19`` works.
Its speed is measured by ``benchmarks/bench_mitsuba_sgd.py`` against the exported GGX
``roughconductor`` blend (the numbers: ``docs/results.md``, "Exports: the Mitsuba 3 SGD
plugin").
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from sgdstat.data.reference import CHANNELS, SGD_PARAMS
from sgdstat.export.bbm import G1_PARAMS

__all__ = ["PARAMS", "drjit_namespace", "sgd_bsdf_dict", "register"]

PARAMS = (*SGD_PARAMS, *G1_PARAMS[:3])
"""Per-channel parameters of the plugin (``theta0`` follows from ``lambda, c, k``)."""


def drjit_namespace():
    """The :class:`sgdstat.backend.Namespace` of Dr.Jit (current Mitsuba variant's types)."""
    import drjit as dr

    from sgdstat.backend import Namespace

    def node_sum(nodes, weights, f, *like):
        return sum(float(w) * f(float(n)) for n, w in zip(nodes, weights, strict=True))

    def no_matvec(a, x):
        raise NotImplementedError("matvec is not available with Dr.Jit")

    return Namespace(
        name="drjit", exp=dr.exp, expm1=lambda x: dr.exp(x) - 1.0, log=dr.log,
        log1p=lambda x: dr.log(1.0 + x), sqrt=dr.sqrt, sin=dr.sin, cos=dr.cos, tan=dr.tan,
        arctan=dr.atan, arctan2=dr.atan2, arccos=dr.acos, tanh=dr.tanh, erf=dr.erf,
        abs=dr.abs, where=dr.select, maximum=dr.maximum, minimum=dr.minimum,
        matvec=no_matvec, cube_root=dr.cbrt, node_sum=node_sum,
    )


def sgd_bsdf_dict(params: Sequence[Mapping], g1: Sequence[Mapping]) -> dict:
    """``mi.load_dict`` description of the plugin for one material.

    Parameters
    ----------
    params : sequence of 3 mappings
        SGD parameters ``rho_d, rho_s, alpha, p, F0, F1`` of red, green, blue.
    g1 : sequence of 3 mappings
        ``lambda, c, k`` of the G1 approximation per channel.
    """
    out = {"type": "sgd"}
    for channel, p, g in zip(CHANNELS, params, g1, strict=True):
        merged = {**p, **g}
        out.update({f"{name}_{channel}": float(merged[name]) for name in PARAMS})
    return out


def register() -> None:
    """Register the ``sgd`` BSDF with Mitsuba for the variant that is set now."""
    import drjit as dr
    import mitsuba as mi

    from sgdstat.models.cook_torrance import brdf_at
    from sgdstat.models.distributions import SGD_G1_APPROX
    from sgdstat.render.color import SRGB_LUMINANCE

    xp = drjit_namespace()
    lum = [float(w) for w in SRGB_LUMINANCE]

    class _Geometry:
        """The fields of :class:`sgdstat.models.cook_torrance.Geometry`, from directions."""

        def __init__(self, wi, wo):
            h = dr.normalize(wi + wo)
            ci, co = mi.Frame3f.cos_theta(wi), mi.Frame3f.cos_theta(wo)
            self.vis = (ci > 0) & (co > 0)
            ci = dr.select(self.vis, xp.minimum(ci, 1.0), 1.0)
            co = dr.select(self.vis, xp.minimum(co, 1.0), 1.0)
            self.theta_h = dr.acos(xp.clip(h.z, -1.0, 1.0))
            self.cos_d = dr.dot(wi, h)
            self.theta_i, self.theta_o = dr.acos(ci), dr.acos(co)
            self.inv_cc = 1.0 / (ci * co)
            self.cos_o = co

    class SGDBSDF(mi.BSDF):
        def __init__(self, props):
            mi.BSDF.__init__(self, props)
            self.channels = [{k: float(props[f"{k}_{c}"]) for k in PARAMS} for c in CHANNELS]
            rho_d = sum(w * p["rho_d"] for w, p in zip(lum, self.channels, strict=True))
            rho_s = sum(w * p["rho_s"] for w, p in zip(lum, self.channels, strict=True))
            total = rho_d + rho_s
            self.p_spec = min(max(rho_s / total if total > 0 else 0.5, 0.1), 0.9)
            alpha = sum(w * p["alpha"] for w, p in zip(lum, self.channels, strict=True))
            self.m = math.sqrt(alpha)
            glossy, diffuse = mi.BSDFFlags.GlossyReflection, mi.BSDFFlags.DiffuseReflection
            self.m_components = [diffuse | mi.BSDFFlags.FrontSide,
                                 glossy | mi.BSDFFlags.FrontSide]
            self.m_flags = diffuse | glossy | mi.BSDFFlags.FrontSide

        def _f_cos(self, wi, wo):
            geo = _Geometry(wi, wo)
            rgb = [brdf_at(SGD_G1_APPROX, p, geo, xp=xp) for p in self.channels]
            return dr.select(geo.vis, mi.Color3f(*rgb) * geo.cos_o, 0.0)

        def _distribution(self):
            return mi.MicrofacetDistribution(mi.MicrofacetType.Beckmann, self.m, True)

        def _pdf(self, wi, wo):
            h = dr.normalize(wi + wo)
            spec = self._distribution().pdf(wi, h) / (4.0 * dr.abs(dr.dot(wo, h)))
            co = mi.Frame3f.cos_theta(wo)
            pdf = (1.0 - self.p_spec) * co / math.pi + self.p_spec * spec
            ok = (co > 0) & (mi.Frame3f.cos_theta(wi) > 0) & dr.isfinite(pdf)
            return dr.select(ok, pdf, 0.0)

        def eval(self, ctx, si, wo, active=True):
            return dr.select(active, self._f_cos(si.wi, wo), 0.0)

        def pdf(self, ctx, si, wo, active=True):
            return dr.select(active, self._pdf(si.wi, wo), 0.0)

        def eval_pdf(self, ctx, si, wo, active=True):
            return self.eval(ctx, si, wo, active), self.pdf(ctx, si, wo, active)

        def sample(self, ctx, si, sample1, sample2, active=True):
            spec = sample1 < self.p_spec
            m, _ = self._distribution().sample(si.wi, sample2)
            wo = dr.select(spec, mi.reflect(si.wi, m),
                           mi.warp.square_to_cosine_hemisphere(sample2))
            pdf = self._pdf(si.wi, wo)
            bs = dr.zeros(mi.BSDFSample3f)
            bs.wo, bs.pdf, bs.eta = wo, pdf, 1.0
            bs.sampled_component = dr.select(spec, mi.UInt32(1), mi.UInt32(0))
            bs.sampled_type = dr.select(spec, mi.UInt32(+mi.BSDFFlags.GlossyReflection),
                                        mi.UInt32(+mi.BSDFFlags.DiffuseReflection))
            active = active & (pdf > 0)
            return bs, dr.select(active, self._f_cos(si.wi, wo) / pdf, 0.0)

        def to_string(self):
            return "SGDBSDF[sgdstat]"

    mi.register_bsdf("sgd", lambda props: SGDBSDF(props))
