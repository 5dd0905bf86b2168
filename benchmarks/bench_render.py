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
        [--spp 64] [--material alum-bronze] [--repeat 1] [--json]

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

__all__ = ["TARGET_S", "benchmark_fits", "tabulate", "run", "main"]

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


def main(argv=None):
    """Command-line entry point (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--merl", help="MERL .binary file of the material (default: tabulated SGD fit)")
    ap.add_argument("--material", default="alum-bronze", help="published material of the fits")
    ap.add_argument("--resolution", type=int, default=256)
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args(argv)
    fits = benchmark_fits(args.material)
    values = read_merl(args.merl) if args.merl else tabulate(*fits["sgd"])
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
