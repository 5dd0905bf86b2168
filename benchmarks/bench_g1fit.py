"""Refit of the G1 approximation: the 300-row comparison and the posterior propagation.

Run: ``python benchmarks/bench_g1fit.py`` (one thread; ``--rows``, ``--draws``,
``--skip-propagation``).

Timed, in wall-clock and CPU seconds of this process (CPU time is the one-core cost
when the machine is shared):

* ``exact G1``: :func:`sgdstat.sgd_G1` for every row on :func:`sgdstat.g1fit.theta_grid`
  (the targets; included in the next line).
* ``g1fit``: :func:`sgdstat.g1fit.compare_with_published` (exact G1, multi-start minimax
  fit, published errors) over the rows. Goal: 300 rows in <= 60 s on one core.
* ``baseline``: in the same run, on the same grid, the exact G1 of each row followed by
  a plain ``scipy.optimize.least_squares`` L2 fit of ``(ln lambda, ln c, ln k)`` with
  the public formula :func:`sgdstat.g1_approx` and a finite-difference Jacobian,
  started from the published ``(lambda, c, k)`` of the row. Like ``g1fit`` it includes
  the exact G1, so their ratio compares the fits.
* ``propagate``: :func:`sgdstat.g1fit.propagate` over ``--draws`` draws of a tight
  cloud around the published (alpha, p) of alum-bronze red (sd 1% in alpha, 0.005 in
  p). Goal: 400 draws in <= 20 s on one core.

For both fits it prints the share of rows whose max error is not above the published
approximation's (same exact G1, same grid) and the median ratio ours/published.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from scipy.optimize import least_squares  # noqa: E402

import sgdstat  # noqa: E402
from sgdstat import g1fit  # noqa: E402
from sgdstat.data.reference import published_g1, published_sgd  # noqa: E402

__all__ = ["baseline_fit", "main"]


class _Clock:
    """Wall and CPU seconds of a ``with`` block."""

    def __enter__(self):
        self.wall, self.cpu = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *exc):
        self.wall = time.perf_counter() - self.wall
        self.cpu = time.process_time() - self.cpu


def baseline_fit(theta, target, lam, c, k):
    """Plain L2 fit of ``(ln lambda, ln c, ln k)`` from a start, finite-difference Jacobian.

    Parameters
    ----------
    theta, target : ndarray, shape (n,)
        Grid (radians) and exact G1.
    lam, c, k : float
        Start (the published parameters).

    Returns
    -------
    max_err : float
        Max absolute error of the L2 optimum on ``theta``.
    """

    def resid(x):
        return sgdstat.g1_approx(theta, np.exp(x[0]), k=np.exp(x[2]), log_c=x[1]) - target

    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        res = least_squares(resid, np.log([lam, c, k]), method="trf", x_scale="jac")
    return float(np.abs(res.fun).max())


def _share_and_ratio(ours, published):
    return float(np.mean(ours <= published)), float(np.median(ours / published))


def main(argv=None) -> None:
    """Run the benchmark and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=300, help="first ROWS rows (default 300)")
    parser.add_argument("--draws", type=int, default=400, help="posterior draws (default 400)")
    parser.add_argument("--skip-propagation", action="store_true")
    args = parser.parse_args(argv)

    sgd, pub = published_sgd(), published_g1()
    rows = list(range(args.rows))
    theta = g1fit.theta_grid()
    print(f"grid: {theta.size} angles; rows: {len(rows)}; one thread")

    def exact(i):
        return sgdstat.sgd_G1(theta, sgd["alpha"].iloc[i], sgd["p"].iloc[i])

    with _Clock() as t_exact:
        for i in rows:
            exact(i)
    with _Clock() as t_ours:
        table = g1fit.compare_with_published(rows=rows, theta=theta)
    with _Clock() as t_base:
        base = np.array([
            baseline_fit(theta, exact(i), pub["lambda"].iloc[i], pub["c"].iloc[i],
                         pub["k"].iloc[i])
            for i in rows
        ])
    published = table["published_max_err"].to_numpy()
    share, ratio = _share_and_ratio(table["max_err"].to_numpy(), published)
    b_share, b_ratio = _share_and_ratio(base, published)

    print(f"{'step':28s} {'wall s':>8s} {'cpu s':>8s}   quality vs published max error")
    print(f"{'exact G1 (in both below)':28s} {t_exact.wall:8.2f} {t_exact.cpu:8.2f}")
    print(f"{'g1fit compare_with_published':28s} {t_ours.wall:8.2f} {t_ours.cpu:8.2f}   "
          f"not worse on {100 * share:.1f}%, median ratio {ratio:.3f}")
    print(f"{'baseline L2 from published':28s} {t_base.wall:8.2f} {t_base.cpu:8.2f}   "
          f"not worse on {100 * b_share:.1f}%, median ratio {b_ratio:.3f}")
    print(f"g1fit / baseline time: {t_ours.cpu / t_base.cpu:.2f} (cpu), "
          f"{t_ours.wall / t_base.wall:.2f} (wall); goal 300 rows <= 60 s on one core")
    print(g1fit.comparison_summary(table))

    if args.skip_propagation:
        return
    rng = np.random.default_rng(13)
    i = int(np.flatnonzero((sgd["material"] == "alum-bronze") & (sgd["channel"] == "red"))[0])
    alpha = sgd["alpha"].iloc[i] * np.exp(0.01 * rng.standard_normal(args.draws))
    p = sgd["p"].iloc[i] + 0.005 * rng.standard_normal(args.draws)
    with _Clock() as t_prop:
        res = g1fit.propagate(alpha, p, theta=theta)
    s = res.summary
    print(f"{'propagate':28s} {t_prop.wall:8.2f} {t_prop.cpu:8.2f}   {args.draws} draws; "
          f"goal 400 draws <= 20 s on one core")
    print(f"  theta0 median {s.loc['theta0', 'median']:.4f} "
          f"[{s.loc['theta0', 'lower']:.4f}, {s.loc['theta0', 'upper']:.4f}], "
          f"max_err median {s.loc['max_err', 'median']:.2e} (point fit "
          f"{res.reference.max_err:.2e}), status counts "
          f"{res.draws['status'].value_counts().to_dict()}")


if __name__ == "__main__":
    main()
