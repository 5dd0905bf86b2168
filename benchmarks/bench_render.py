"""Benchmark of the sphere renders: one material's four renders under the sky.

Target (tracker issue 8): the measured-data, SGD, Beckmann and GGX renders of one material
at 256 x 256 with 64 samples per pixel take at most 30 s together on one core. The baseline
measured in the same run is the deterministic point-light render of the data at the same
resolution, and the script prints every time and its ratio to that baseline, so runs on
loaded or different machines stay comparable: each render alone with its own proposal,
their total, and the four rendered from one set of samples (``shared``, as the workflow
renders them). It reports wall-clock and CPU (process) time, and the target applies to
the CPU time of the shared render (what one dedicated core takes; the wall time is longer
when other jobs share the core).

Usage::

    OMP_NUM_THREADS=1 python benchmarks/bench_render.py [--merl FILE.binary] [--resolution 256]
        [--spp 64] [--material alum-bronze] [--repeat 1] [--json] [--engines]

``--engines`` times the two routes of the fitted models' BRDFs instead
(:class:`~sgdstat.render.analytic.AnalyticBRDF`, ``engine="symbolic"``: NumPy, the old
route; ``"compiled"``: :mod:`sgdstat.render.brdf_kernel`), alternately in the same run
(old, new, new, old, ...; ``--repeat`` pairs, default 3 here): the BRDF evaluation of
one chunk of pixels (``CHUNK_PIXELS`` pixels times ``--spp`` directions of the
comparison's proposal, fresh ones for every evaluation, so the SGD table's design matrix
is built by the first SGD fit and reused by the second, as in a render) for the workflow's
four fits (SGD, Beckmann, GGX and an SGD posterior-mean stand-in with ``alpha`` 5%
larger), and the render rule's comparison (:func:`~sgdstat.render.compare.render_comparison`
at ``--resolution`` and ``--spp``, seed 17; the PNG writing that follows it does not
depend on the engine). It prints the median CPU seconds of each route and their ratio.

Without ``--merl`` the data are the published SGD fit of ``--material`` (Bagher et al.
2012, ``sgdstat.data.reference``) tabulated on the standard 90 x 90 x 180 MERL grid, with the
bins at ``theta_d >= 88 deg`` marked invalid (not timed). The fitted models are that SGD
fit and Beckmann / GGX lobes with roughness ``sqrt(2) alpha`` and the same ``rho`` and
Fresnel values (their values do not matter for the timing). Times are medians over
``--repeat`` runs (at least 5 for the short baseline).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

from sgdstat.data.merl_io import MERL_DIMS, bin_angles, read_merl
from sgdstat.data.reference import published_params
from sgdstat.models.cook_torrance import brdf
from sgdstat.render.analytic import analytic_material
from sgdstat.render.lighting import PointLight, SkyEnvironment
from sgdstat.render.material import Material
from sgdstat.render.merl_lookup import MerlTable
from sgdstat.render.proposal import SeedProposal
from sgdstat.render.sphere import render_sphere, render_spheres

__all__ = ["TARGET_S", "benchmark_fits", "tabulate", "run", "compare_engines", "main"]

TARGET_S = 30.0
"""Target wall time of the four renders, seconds."""


def benchmark_fits(material):
    """SGD (published), Beckmann and GGX parameter lists of the benchmark, R, G, B."""
    sgd = [published_params(material, c) for c in range(3)]
    lobe = {k: v for k, v in sgd[0].items() if k not in ("alpha", "p")}
    beckmann = [dict({k: p[k] for k in lobe}, m=np.sqrt(2.0) * p["alpha"]) for p in sgd]
    ggx = [dict({k: p[k] for k in lobe}, alpha=np.sqrt(2.0) * p["alpha"]) for p in sgd]
    return {"sgd": ("sgd", sgd), "beckmann": ("beckmann", beckmann), "ggx": ("ggx", ggx)}


def tabulate(model, params, dims=MERL_DIMS):
    """A MERL-format table (3, *dims) of a model, invalid (-1) at ``theta_d >= 88 deg``."""
    th, td, pd = np.meshgrid(*bin_angles(dims), indexing="ij")
    values = np.stack([brdf(model, p, th, td, pd) for p in params])
    return np.where(td[None] >= np.deg2rad(88.0), -1.0, values)


def _timed(fn, repeat):
    """Median wall-clock and CPU (process) seconds of ``repeat`` calls."""
    wall, cpu = [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return statistics.median(wall), statistics.median(cpu)


def run(values, fits, *, resolution=256, spp=64, repeat=1, seed=0):
    """Time the baseline and the four renders.

    Parameters
    ----------
    values : ndarray, shape (3, n_h, n_d, n_phi)
        The measured data (MERL format, 1/sr).
    fits : dict
        ``{"sgd": (model, params), "beckmann": ..., "ggx": ...}``.
    resolution, spp, repeat, seed : int

    Returns
    -------
    dict
        ``(wall, cpu)`` seconds of ``baseline_point_light`` and of each render, their
        ``total``, the ``ratio`` of the total to the baseline (wall and CPU) and
        ``target_s``, and ``shared``: the four rendered by one
        :func:`~sgdstat.render.sphere.render_spheres` call from the data render's proposal,
        as :func:`~sgdstat.render.compare.render_comparison` does. CPU (process) time is
        what one dedicated core would take when the machine is shared; the target applies
        to the shared time.
    """
    table = MerlTable(values)
    data = Material(table, SeedProposal(*fits["sgd"], defensive=0.5), "data")
    sky = SkyEnvironment()
    out = {"resolution": resolution, "spp": spp}
    out["baseline_point_light"] = _timed(
        lambda: render_sphere(data, PointLight(), resolution=resolution), max(5, repeat)
    )
    materials = {"data": data, **{k: analytic_material(m, p, k) for k, (m, p) in fits.items()}}
    for label, mat in materials.items():
        out[label] = _timed(
            lambda m=mat: render_sphere(m, sky, resolution=resolution, spp=spp, seed=seed), repeat
        )
    out["total"] = tuple(sum(out[k][i] for k in materials) for i in range(2))
    out["ratio"] = tuple(out["total"][i] / out["baseline_point_light"][i] for i in range(2))
    brdfs = {label: mat.evaluate for label, mat in materials.items()}
    out["shared"] = _timed(
        lambda: render_spheres(brdfs, data.proposal, sky, resolution=resolution, spp=spp,
                               seed=seed),
        repeat,
    )
    out["target_s"] = TARGET_S
    return out


def compare_engines(values, fits, *, resolution=256, spp=64, repeat=3, seed=17):
    """Time the NumPy (``"symbolic"``) and compiled BRDF routes alternately.

    Parameters
    ----------
    values : ndarray, shape (3, n_h, n_d, n_phi)
        The measured data (MERL format, 1/sr).
    fits : dict
        ``{"sgd": (model, params), "beckmann": ..., "ggx": ...}``; an SGD posterior-mean
        stand-in (``alpha`` 5% larger) is added as the workflow renders one.
    resolution, spp, repeat, seed : int

    Returns
    -------
    dict
        ``{"chunk": {label: {"symbolic": cpu s, "compiled": cpu s}}, "comparison":
        {"symbolic": (wall, cpu), "compiled": (wall, cpu)}}``: medians over ``repeat``
        rounds; ``chunk`` also has the label ``"all"`` (the four fits together).
    """
    from sgdstat.geometry import half_diff_above
    from sgdstat.render.analytic import AnalyticBRDF, rgb_geometry
    from sgdstat.render.compare import render_comparison
    from sgdstat.render.sphere import CHUNK_PIXELS, SphereView

    fits = dict(fits)
    model, params = fits["sgd"]
    fits["sgd_posterior_mean"] = (model, [dict(p, alpha=1.05 * p["alpha"]) for p in params])
    engines = ("symbolic", "compiled")
    brdfs = {e: {k: AnalyticBRDF(m, p, engine=e) for k, (m, p) in fits.items()}
             for e in engines}
    if brdfs["compiled"]["sgd"].engine != "compiled":
        raise RuntimeError("the compiled route is not available (no C compiler?)")
    view = SphereView(resolution)
    sel = slice(0, min(CHUNK_PIXELS, len(view.normals)))
    wo = view.view_local[sel][:, None, :]
    proposal = SeedProposal(*fits["sgd"], defensive=0.5)
    order = [e for r in range(repeat) for e in (engines if r % 2 == 0 else engines[::-1])]
    chunk = {k: {e: [] for e in engines} for k in [*fits, "all"]}
    for r in range(repeat):
        for e in order[2 * r: 2 * r + 2]:
            # fresh directions: the table's design matrix (cached by content) is built by
            # the first SGD fit of each evaluation
            u = np.random.default_rng([seed, r, engines.index(e)]).random((wo.shape[0], spp, 3))
            above, *angles = half_diff_above(proposal.sample(wo, u), wo)
            geometry = rgb_geometry(*angles)
            total = 0.0
            for label, f in brdfs[e].items():
                c0 = time.process_time()
                f.at_geometry(above, geometry)
                chunk[label][e].append(time.process_time() - c0)
                total += chunk[label][e][-1]
            chunk["all"][e].append(total)
    comparison = {e: [] for e in engines}
    for e in order:
        comparison[e].append(_timed(
            lambda e=e: render_comparison(values, fits, lighting="sky", resolution=resolution,
                                          spp=spp, seed=seed, engine=e), 1))
    return {
        "resolution": resolution, "spp": spp, "repeat": repeat,
        "chunk": {k: {e: statistics.median(v[e]) for e in engines} for k, v in chunk.items()},
        "comparison": {e: tuple(statistics.median(t[i] for t in comparison[e])
                                for i in range(2)) for e in engines},
    }


def _print_engines(res):
    print(f"BRDF routes, NumPy (symbolic, old) and compiled (new), alternately, "
          f"{res['repeat']} rounds, median CPU s")
    print(f"  one chunk of pixels x {res['spp']} directions")
    print(f"  {'':>20}  {'numpy':>9} {'compiled':>9} {'ratio':>7}")
    for label, t in res["chunk"].items():
        print(f"  {label:>20}  {t['symbolic']:9.4f} {t['compiled']:9.4f} "
              f"{t['symbolic'] / t['compiled']:7.2f}")
    old, new = res["comparison"]["symbolic"], res["comparison"]["compiled"]
    print(f"  render_comparison, {res['resolution']} x {res['resolution']}, {res['spp']} spp, "
          f"sky (wall s: {old[0]:.2f} numpy, {new[0]:.2f} compiled)")
    print(f"  {'comparison':>20}  {old[1]:9.3f} {new[1]:9.3f} {old[1] / new[1]:7.2f}")


def main(argv=None):
    """Command-line entry point (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--merl", help="MERL .binary file of the material (default: tabulated SGD fit)")
    ap.add_argument("--material", default="alum-bronze", help="published material of the fits")
    ap.add_argument("--resolution", type=int, default=256)
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--repeat", type=int, default=None,
                    help="runs per timing (default 1; pairs of rounds with --engines: 3)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--engines", action="store_true",
                    help="time the NumPy and compiled BRDF routes instead (module docstring)")
    args = ap.parse_args(argv)
    fits = benchmark_fits(args.material)
    values = read_merl(args.merl) if args.merl else tabulate(*fits["sgd"])
    if args.engines:
        res = compare_engines(values, fits, resolution=args.resolution, spp=args.spp,
                              repeat=args.repeat or 3)
        if args.json:
            print(json.dumps(res))
        else:
            _print_engines(res)
        return
    args.repeat = args.repeat or 1
    res = run(values, fits, resolution=args.resolution, spp=args.spp, repeat=args.repeat)
    if args.json:
        print(json.dumps(res))
        return
    base = res["baseline_point_light"]
    print(
        f"{args.material}: {args.resolution} x {args.resolution}, {args.spp} samples per pixel, sky"
    )
    print(f"  {'':>9}  {'wall s':>8} {'cpu s':>8} {'x baseline (cpu)':>17}")
    print(f"  {'baseline':>9}  {base[0]:8.2f} {base[1]:8.2f}   (point light, deterministic)")
    for k in ("data", "sgd", "beckmann", "ggx"):
        print(f"  {k:>9}  {res[k][0]:8.2f} {res[k][1]:8.2f} {res[k][1] / base[1]:17.1f}")
    total = res["total"]
    print(f"  {'total':>9}  {total[0]:8.2f} {total[1]:8.2f} {res['ratio'][1]:17.1f}")
    shared = res["shared"]
    print(f"  {'shared':>9}  {shared[0]:8.2f} {shared[1]:8.2f} {shared[1] / base[1]:17.1f}"
          f"   (the four from the data's samples, as render_comparison does: "
          f"{total[1] / shared[1]:.2f}x faster than the total)")
    verdict = "met" if shared[1] <= TARGET_S else "NOT met"
    print(f"  target {TARGET_S:.0f} s on one core (cpu, shared): {verdict}")


if __name__ == "__main__":
    main()
