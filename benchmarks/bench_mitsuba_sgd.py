"""Benchmark of the Mitsuba 3 SGD plugin (sgdstat.export.mitsuba_sgd) against the exported
GGX scene (Mitsuba's C++ ``roughconductor`` blend), measured in the same run.

Two timings per BSDF, in the ``llvm_ad_rgb`` variant (medians over ``--repeat`` runs,
after one warm-up run that compiles the kernels): ``eval`` of ``--pairs`` random direction
pairs, and a render of a sphere under a constant environment (``--size`` pixels square,
``--spp`` samples per pixel, path tracer of depth 3). Material: the published SGD
parameters and G1 approximation of ``--material``; the GGX scene uses ``alpha =
sqrt(alpha_SGD)`` with the same ``rho_d, rho_s, F0, F1``. Needs the ``render`` extra.

Usage::

    python benchmarks/bench_mitsuba_sgd.py [--material alum-bronze] [--pairs 1048576]
        [--size 128] [--spp 32] [--repeat 5] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import timeit

import numpy as np

__all__ = ["run", "main"]


def _median_time(fn, repeat):
    fn()  # warm-up: kernel compilation
    return statistics.median(timeit.repeat(fn, number=1, repeat=repeat))


def run(material="alum-bronze", pairs=1 << 20, size=128, spp=32, repeat=5) -> dict:
    """Timings (seconds) of both BSDFs and their ratios (plugin / C++ GGX)."""
    import xml.etree.ElementTree as ET

    import drjit as dr
    import mitsuba as mi

    mi.set_variant("llvm_ad_rgb")
    from sgdstat.data.reference import CHANNELS, published_g1, published_params
    from sgdstat.export.mitsuba import mitsuba_xml
    from sgdstat.export.mitsuba_sgd import register, sgd_bsdf_dict

    register()
    g1 = published_g1()
    params = [published_params(material, c) for c in CHANNELS]
    points = [g1[(g1.material == material) & (g1.channel == c)].iloc[0] for c in CHANNELS]
    points = [{k: float(r[k]) for k in ("lambda", "c", "k")} for r in points]
    ggx = {c: {**p, "alpha": p["alpha"] ** 0.5} for c, p in zip(CHANNELS, params, strict=True)}
    blend = ET.fromstring(mitsuba_xml(material, "ggx", ggx)).find("bsdf")
    blend.set("version", "3.0.0")
    bsdfs = {"sgd_plugin": sgd_bsdf_dict(params, points),
             "ggx_cpp": mi.load_string(ET.tostring(blend, encoding="unicode"))}

    rng = np.random.default_rng(0)

    def directions(n):
        t, p = rng.uniform(0, 1.4, n), rng.uniform(0, 2 * np.pi, n)
        return mi.Vector3f(*(mi.Float(v.astype(np.float32)) for v in
                             (np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t))))

    si = dr.zeros(mi.SurfaceInteraction3f, pairs)
    si.wi = directions(pairs)
    wo = directions(pairs)
    out = {"material": material, "pairs": pairs, "size": size, "spp": spp}
    for name, desc in bsdfs.items():
        bsdf = mi.load_dict(desc) if isinstance(desc, dict) else desc

        def evaluate(bsdf=bsdf):
            value = bsdf.eval(mi.BSDFContext(), si, wo)
            dr.eval(value)
            dr.sync_thread()

        scene = mi.load_dict({
            "type": "scene", "integrator": {"type": "path", "max_depth": 3},
            "sensor": {"type": "perspective", "fov": 30,
                       "to_world": mi.ScalarTransform4f().look_at(
                           origin=[0, 0, 5], target=[0, 0, 0], up=[0, 1, 0]),
                       "film": {"type": "hdrfilm", "width": size, "height": size},
                       "sampler": {"type": "independent", "sample_count": spp}},
            "emitter": {"type": "constant"},
            "sphere": {"type": "sphere", "bsdf": bsdf},
        })

        def render(scene=scene):
            image = mi.render(scene, spp=spp)
            dr.eval(image)
            dr.sync_thread()

        out[f"{name}_eval_s"] = _median_time(evaluate, repeat)
        out[f"{name}_render_s"] = _median_time(render, max(1, repeat // 2))
    for what in ("eval", "render"):
        out[f"{what}_ratio"] = out[f"sgd_plugin_{what}_s"] / out[f"ggx_cpp_{what}_s"]
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--material", default="alum-bronze")
    parser.add_argument("--pairs", type=int, default=1 << 20)
    parser.add_argument("--size", type=int, default=128)
    parser.add_argument("--spp", type=int, default=32)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    result = run(args.material, args.pairs, args.size, args.spp, args.repeat)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        for key, value in result.items():
            print(f"{key:22s} {value:.4g}" if isinstance(value, float) else f"{key:22s} {value}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
