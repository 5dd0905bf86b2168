"""Benchmark of the smooth SGD G1 table (sgdstat.models.sgd_table).

Prints the build time of the default table (wall and CPU seconds, one core), its
accuracy against the exact quadrature, and evaluation throughput in ns per sample on
``--n`` angles (default 1.1 million, a MERL channel) for

* NumPy case (a): ``theta (n,)``, scalar ``alpha, p`` (design cold and cached);
* NumPy case (b): ``theta (n,)``, ``alpha, p (nw, 1)`` (ns per sample and walker);
* NumPy case (c): ``theta, alpha, p`` all of shape ``(m,)`` (rendering, tests);
* CasADi MX: value, and value + gradient of ``sum(G1)``, of a ``casadi.Function``; also
  the equivalent ``xp.matvec(design, coefficients)`` form that the table does not use.

Each line gives its ratio to a baseline measured in the same run on the same points: the
Beckmann closed-form G1 (NumPy, or CasADi MX for the CasADi lines). Run::

    OMP_NUM_THREADS=1 python benchmarks/bench_sgd_table.py [--n N] [--nw NW] [--skip-build]

Wall times on a shared machine include waiting for the CPU; the build also reports CPU
time (``time.process_time``), which is what the 60 s budget refers to.
"""

from __future__ import annotations

import argparse
import math
import os
import time

import casadi as ca
import numpy as np

from sgdstat.backend import CASADI
from sgdstat.models import sgd_table as st
from sgdstat.models import sgd_table_cache as tc
from sgdstat.models.beckmann import beckmann_G1


def best_of(fn, repeat):
    """Minimum wall time of ``repeat`` calls of ``fn`` (seconds)."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def line(label, seconds, count, base_ns=None):
    """Print ``seconds`` as ns per item over ``count`` items, with a ratio to ``base_ns``."""
    ns = seconds / count * 1e9
    ratio = f"  x{ns / base_ns:7.2f} baseline" if base_ns else ""
    print(f"  {label:<52s} {ns:10.2f} ns/sample{ratio}")
    return ns


def bench_build():
    t0, c0 = time.perf_counter(), time.process_time()
    table = st.build_table(st.DEFAULT_SPEC)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    print(f"build of the default table {table.coef.shape}: {wall:.1f} s wall, {cpu:.1f} s CPU")


def bench_accuracy(table, rng, n=100_000):
    from sgdstat.models.sgd import sgd_G1

    print(f"max |G1_table - G1_exact| on {n} random points:")
    for a_min, p_max in ((1e-5, 3.0), (1e-6, 4.0)):
        for name, u_range in (("theta uniform", None), ("log cot theta on [-30, 3]", (-30, 3))):
            if u_range is None:
                theta = rng.uniform(0, 0.5 * math.pi, n)
            else:
                theta = np.arctan(np.exp(-rng.uniform(*u_range, n)))
            alpha = np.exp(rng.uniform(math.log(a_min), math.log(2.0), n))
            p = rng.uniform(0, p_max, n)
            err = np.abs(table.g1(theta, alpha, p) - sgd_G1(theta, alpha, p)).max()
            print(f"  alpha in [{a_min:g}, 2], p in [0, {p_max:g}], {name:<26s} {err:.2e}")


def bench_numpy(table, theta, nw, repeat, rng):
    n = theta.size
    print(f"NumPy, n = {n}:")
    base = line(
        "baseline: Beckmann closed form, scalar m",
        best_of(lambda: beckmann_G1(theta, 0.1), repeat),
        n,
    )
    fresh = [theta + 1e-12 * k for k in range(repeat)]  # distinct contents: design not cached
    it = iter(fresh)
    line(
        "(a) g1(theta, alpha, p), design computed",
        best_of(lambda: table.g1(next(it), 0.01, 1.3), repeat),
        n,
        base,
    )
    table.g1(theta, 0.01, 1.3)
    line(
        "(a) g1(theta, alpha, p), design cached",
        best_of(lambda: table.g1(theta, 0.01, 1.3), repeat),
        n,
        base,
    )
    design = table.design(theta)
    line(
        "(a) design @ coefficients(alpha, p)",
        best_of(lambda: design @ table.coefficients(0.01, 1.3), repeat),
        n,
        base,
    )
    alpha = np.exp(rng.uniform(math.log(1e-5), math.log(2.0), (nw, 1)))
    p = rng.uniform(0, 3, (nw, 1))
    m = np.sqrt(alpha)
    print(f"NumPy batched, n = {n}, nw = {nw} (per sample and walker):")
    base_b = line(
        "baseline: Beckmann closed form, m (nw, 1)",
        best_of(lambda: beckmann_G1(theta, m), repeat),
        n * nw,
    )
    line(
        "(b) g1(theta, alpha (nw,1), p (nw,1)), design cached",
        best_of(lambda: table.g1(theta, alpha, p), repeat),
        n * nw,
        base_b,
    )
    m = min(n, 200_000)
    th, al, pp = theta[:m], np.exp(rng.uniform(-11.5, 0.69, m)), rng.uniform(0, 3, m)
    print(f"NumPy general broadcasting, theta, alpha, p all ({m},):")
    base_c = line(
        "baseline: Beckmann closed form, m (n,)",
        best_of(lambda: beckmann_G1(th, np.sqrt(al)), repeat),
        m,
    )
    line(
        "(c) g1(theta, alpha, p), 64 gathers per point",
        best_of(lambda: table.g1(th, al, pp), repeat),
        m,
        base_c,
    )


def bench_casadi(table, theta, repeat):
    n = theta.size
    print(f"CasADi MX, n = {n} (casadi.Function evaluation):")
    a, q, m = ca.MX.sym("alpha"), ca.MX.sym("p"), ca.MX.sym("m")
    t0 = time.perf_counter()
    g_beck = beckmann_G1(ca.DM(theta), m, xp=CASADI)
    f_beck = ca.Function("beck", [m], [g_beck])
    fg_beck = ca.Function("beck_g", [m], [ca.sum1(g_beck), ca.gradient(ca.sum1(g_beck), m)])
    print(f"  baseline expression build: {time.perf_counter() - t0:.2f} s")
    base_v = line("baseline: Beckmann value", best_of(lambda: f_beck(0.1), repeat), n)
    base_g = line("baseline: Beckmann value + gradient", best_of(lambda: fg_beck(0.1), repeat), n)
    x = ca.vertcat(a, q)
    t0 = time.perf_counter()
    g_tab = table.g1(theta, a, q, xp=CASADI)
    print(f"  table expression build (design, gathers): {time.perf_counter() - t0:.2f} s")
    f_tab = ca.Function("tab", [a, q], [g_tab])
    fg_tab = ca.Function("tab_g", [a, q], [ca.sum1(g_tab), ca.gradient(ca.sum1(g_tab), x)])
    line("table value", best_of(lambda: f_tab(0.01, 1.3), repeat), n, base_v)
    line("table value + gradient (alpha, p)", best_of(lambda: fg_tab(0.01, 1.3), repeat), n, base_g)
    g_mv = CASADI.matvec(table.design(theta), table.coefficients(a, q, xp=CASADI))
    f_mv = ca.Function("mv", [a, q], [g_mv])
    fg_mv = ca.Function("mv_g", [a, q], [ca.sum1(g_mv), ca.gradient(ca.sum1(g_mv), x)])
    line(
        "(not used) xp.matvec(design, c): value",
        best_of(lambda: f_mv(0.01, 1.3), repeat),
        n,
        base_v,
    )
    line(
        "(not used) xp.matvec(design, c): value + gradient",
        best_of(lambda: fg_mv(0.01, 1.3), repeat),
        n,
        base_g,
    )


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--n", type=int, default=1_100_000, help="number of angles")
    parser.add_argument("--nw", type=int, default=32, help="walkers in the batched case")
    parser.add_argument("--repeat", type=int, default=3, help="timings: best of this many")
    parser.add_argument("--skip-build", action="store_true", help="do not time a fresh build")
    args = parser.parse_args(argv)
    print(f"OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', 'unset')}")
    rng = np.random.default_rng(2012)
    if not args.skip_build:
        bench_build()
    table = tc.get_table()
    bench_accuracy(table, rng)
    theta = rng.uniform(0.0, 0.5 * math.pi, args.n)
    bench_numpy(table, theta, args.nw, args.repeat, rng)
    bench_casadi(table, theta, args.repeat)


if __name__ == "__main__":
    main()
