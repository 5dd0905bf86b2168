"""Benchmark: IPOPT/CasADi fits against scipy.optimize.least_squares (TRF, FD Jacobian).

Same data, objective and start for both: noisy synthetic MERL data of a published row
(SGD truth, mapped to Beckmann by ``params_from_sgd``), the default cube-root Gaussian
objective ``sum w r^2 / (2 W)``, and the best candidate of the multi-start design
(linear start). SciPy gets the same feasible set by writing ``F1 = F0 - 1 + s`` with
``s >= 0`` and box bounds on the rest (log m, log alpha as in IPOPT). Printed per case:
CPU seconds of each (IPOPT including setting up its objective: the compiled engine's
per-sample features, or the symbolic engine's CasADi expression), time ratio
scipy / ipopt and final-objective ratio ipopt / scipy (<= 1 means IPOPT is at least as
good); at full resolution also the staged IPOPT path that ``fit_channel`` uses after its
multi-start (IPOPT on a 50,000-sample stratified subsample, then the warm-started polish
on all samples) from the same start, plus the whole ``fit_channel`` (multi-start on
5,000 samples, polish on 50,000 then all samples, Laplace) for the three channels.

``--engine`` picks the IPOPT objective (:data:`sgdstat.fit.cbuild.ENGINES`; default
``auto``: the compiled C kernel when gcc works). The compiled libraries are built once
per machine and cached on disk, and loaded once per process by an untimed fit on 2,000
samples (the SciPy side likewise starts with its NumPy sample geometry cached); the
timed IPOPT runs include setting up the kernel's per-sample arrays for their data (a fresh
``Likelihood`` each round). Each case runs ``--rounds`` interleaved rounds (default 5) of
IPOPT, SciPy and, at full resolution, the staged path, and prints the best CPU time of
each: a single 50 ms run varies by a factor of 2 on a shared machine.

Run ``python benchmarks/bench_fit.py [--models beckmann sgd] [--sizes 50000 full]
[--engine symbolic] [--rounds 5]``; single core (set ``OMP_NUM_THREADS=1``). CPU time is reported
because the machine may be shared.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
from scipy.optimize import least_squares

from sgdstat.data.reductions import subsample
from sgdstat.data.reference import CHANNELS, published_params
from sgdstat.data.synth import NoiseModel, params_from_sgd, synthesize
from sgdstat.fit.active_set import POLISH_OPTIONS, polish, refine_active
from sgdstat.fit.cbuild import ENGINES
from sgdstat.fit.ipopt import IpoptProblem
from sgdstat.fit.likelihood import Likelihood
from sgdstat.fit.mle import fit_channel
from sgdstat.fit.starts import start_points

MATERIAL = "alum-bronze"


def _material(model):
    truth = [params_from_sgd(model, published_params(MATERIAL, c)) for c in CHANNELS]
    return synthesize(model, truth, noise=NoiseModel(kind="lognormal", sigma=0.05), seed=0)


def _scipy_fit(lik, start):
    """least_squares on the same objective; returns (objective, cpu seconds, nfev)."""
    names = lik.space.model_names
    c = lik.space.fresnel_max
    scale = np.sqrt(lik.weight / lik.total_weight)

    def to_nat(v):
        nat = {}
        for n, x in zip(names, v, strict=True):
            nat[n] = math.exp(x) if n in lik.space.log_scale else x
        nat["F1"] = nat["F0"] - c + v[names.index("F1")]
        return nat

    def res(v):
        return scale * lik.residuals(to_nat(v))

    x0, lo, hi = [], [], []
    for n in names:
        a, b = lik.space.bounds[n]
        if n == "F1":
            x0.append(start["F1"] - start["F0"] + c)
            a, b = 0.0, np.inf
        elif n in lik.space.log_scale:
            x0.append(math.log(start[n]))
            a, b = math.log(a), math.log(b)
        else:
            x0.append(start[n])
        lo.append(a)
        hi.append(b)
    x0 = np.clip(np.array(x0), np.array(lo) + 1e-12, np.array(hi) - 1e-12)
    t = time.process_time()
    out = least_squares(res, x0, bounds=(lo, hi), method="trf", jac="2-point",
                        xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=2000)
    return float(lik.objective(to_nat(out.x))), time.process_time() - t, out.nfev


def _ipopt_fit(lik, start, engine):
    t = time.process_time()
    prob = IpoptProblem(lik, lik.space.model_names, engine=engine)
    sol = prob.solve(lik.space.to_box(start)[prob.index])
    return sol["objective"], time.process_time() - t, sol["iterations"], sol["status"]


def _staged_fit(data, model, start, engine, seed=0):
    """What ``fit_channel`` does after its multi-start: IPOPT on a 50,000-sample stratified
    subsample from ``start``, then the warm-started polish on all samples (with the
    near-active refinement). Returns (objective on all samples, cpu seconds)."""
    t = time.process_time()
    mid = Likelihood(subsample(data, 50000, seed=seed), model)
    prob = IpoptProblem(mid, mid.space.model_names, engine=engine)
    res = refine_active(prob, prob.solve(mid.space.to_box(start)[prob.index]))
    full = Likelihood(data, model)
    final = polish(IpoptProblem(full, full.space.model_names, ipopt=POLISH_OPTIONS,
                                engine=engine), res)
    return final["objective"], time.process_time() - t


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", nargs="+", default=["beckmann", "sgd"])
    parser.add_argument("--sizes", nargs="+", default=["50000", "full"])
    parser.add_argument("--no-full-fit", action="store_true", help="skip the fit_channel timing")
    parser.add_argument("--rounds", type=int, default=5,
                        help="interleaved rounds per case; the best CPU time of each is kept")
    parser.add_argument("--engine", default="auto", choices=ENGINES,
                        help="IPOPT objective engine (default auto: compiled when gcc works)")
    args = parser.parse_args(argv)
    for model in args.models:
        material = _material(model)
        data = material.channel(1)
        # load this process's kernels (trace, shared library, G1 table) before timing,
        # as SciPy's side has its NumPy geometry cached by start_points below
        warm = Likelihood(subsample(data, 2000, seed=1), model)
        _ipopt_fit(warm, min(start_points(warm), key=warm.objective), args.engine)
        for size in args.sizes:
            d = data if size == "full" else subsample(data, int(size), seed=0)
            lik = Likelihood(d, model)
            starts = start_points(lik)
            start = min(starts, key=lik.objective)
            t_ip = t_sp = t_st = math.inf
            for _ in range(args.rounds):  # interleaved; each IPOPT round sets up afresh
                f_ip, t, it, status = _ipopt_fit(Likelihood(d, model), start, args.engine)
                t_ip = min(t_ip, t)
                f_sp, t, nfev = _scipy_fit(lik, start)
                t_sp = min(t_sp, t)
                if len(d) > 50000:
                    f_st, t = _staged_fit(d, model, start, args.engine)
                    t_st = min(t_st, t)
            print(f"{model:9s} n={lik.n:8d}  ipopt {t_ip:7.3f} s ({it} it, {status})  "
                  f"scipy {t_sp:7.3f} s ({nfev} fev)  time scipy/ipopt {t_sp / t_ip:6.2f}  "
                  f"objective ipopt/scipy {f_ip / f_sp:.9f}", flush=True)
            if len(d) > 50000:
                print(f"{model:9s} n={lik.n:8d}  staged ipopt (50,000 then all) {t_st:7.3f} s  "
                      f"time scipy/staged {t_sp / t_st:6.2f}  "
                      f"objective staged/scipy {f_st / f_sp:.9f}", flush=True)
        if not args.no_full_fit:
            for c, color in enumerate(CHANNELS):
                t = time.process_time()
                res = fit_channel(material.channel(c), model, subsample=5000, engine=args.engine)
                print(f"{model:9s} fit_channel {color:5s} n={res.n_samples}: "
                      f"{time.process_time() - t:.2f} s CPU ({res.wall_time:.2f} s wall), "
                      f"{res.status}, objective {res.objective:.9e}", flush=True)


if __name__ == "__main__":
    main()
