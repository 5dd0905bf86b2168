"""Benchmarks of the posterior sampler (not a test: numbers are printed, nothing asserted).

Times are process CPU seconds (``time.process_time``), which equal wall seconds on an
idle core and stay meaningful on a shared machine; the posterior also reports wall time.

1. Log-posterior throughput, walker evaluations per second, of the sampler's batched
   ``LogPosterior`` (one call for all walkers, the compiled log-likelihood of
   :mod:`sgdstat.fit.batch_kernel`) against a per-walker NumPy loop (``LogPosterior`` of
   ``Likelihood.loglike`` called once per walker), in the same run, on an SGD channel of
   ``--n-sub`` samples (the workflow's default subsample), for the half-ensemble emcee
   passes per call and for all ``--nwalkers`` walkers; the NumPy log-likelihood batched
   over the walkers is timed too. Each is the best of 5 interleaved rounds. Goal: >= 10x.
2. Wall time of a converged SGD posterior for one channel at the workflow's default
   settings (the schema's ``posterior`` defaults, :data:`sgdstat.config.DEFAULTS`:
   subsample, walkers, chain length, honest scale, as ``sgdstat.pipeline.sample_channel``
   passes them to
   :func:`sgdstat.posterior.sampler.sample_posterior`), on synthetic
   data from the published parameters of ``--material`` on ``--grid``. The start is the
   maximum-likelihood fit (``--start mle``, timed separately) or the Laplace
   approximation at the true parameters (``--start truth``, isolates the sampler).
   Run once per ``--moves`` entry (default ``de`` as the baseline, then the default
   ``laplace``), with the ratio of each wall time to the first.
   Goal: <= 60 s on one core (run with ``OMP_NUM_THREADS=1``).

Usage::

    OMP_NUM_THREADS=1 python benchmarks/bench_posterior.py [--grid 90 90 180] [--start mle]
"""

from __future__ import annotations

import argparse
import json
import time
import warnings

import numpy as np

from sgdstat.config import DEFAULTS


def synthetic_channel(material: str, grid, seed: int):
    from sgdstat.data.reference import SGD_PARAMS, published_params
    from sgdstat.data.synth import NoiseModel, synthesize

    truth = published_params(material, "red")
    noise = NoiseModel(kind="lognormal", sigma=0.05)
    mat = synthesize("sgd", truth, dims=tuple(grid), noise=noise, seed=seed)
    return mat.channel(0), {k: float(truth[k]) for k in SGD_PARAMS}


def throughput(data, n_sub: int, nwalkers: int, repeats: int, seed: int,
               rounds: int = 5) -> dict:
    """Walker evaluations per second of the three log posteriors; each is timed in
    ``rounds`` rounds of ``repeats`` calls, the rounds interleaved, and its best round is
    kept (the usual estimate of the cost on a machine shared with other jobs)."""
    from sgdstat.data.reductions import subsample
    from sgdstat.fit.likelihood import Likelihood
    from sgdstat.posterior.density import LogPosterior, batched_loglike
    from sgdstat.posterior.priors import Prior

    like = Likelihood(subsample(data, n_sub, seed=seed), "sgd", "gaussian_cbrt")
    space = like.space
    prior = Prior(space.names)
    compiled = LogPosterior(batched_loglike(like, "compiled"), space, prior)
    numpy = LogPosterior(like.loglike, space, prior)
    draws = prior.sample(nwalkers, seed=seed)
    draws["sigma"] = np.full(nwalkers, 0.05)
    z = space.to_box(draws)
    calls = {
        "batched": lambda: compiled(z),
        "batched_numpy": lambda: numpy(z),
        "loop": lambda: np.array([numpy(z[i : i + 1])[0] for i in range(nwalkers)]),
    }
    values = {k: f() for k, f in calls.items()}  # warm-up (G1 table load)
    best = dict.fromkeys(calls, np.inf)
    for _ in range(rounds):
        for k, f in calls.items():
            t0 = time.process_time()
            for _ in range(repeats):
                f()
            best[k] = min(best[k], (time.process_time() - t0) / repeats)
    np.testing.assert_allclose(values["batched"], values["loop"], rtol=1e-10)
    np.testing.assert_allclose(values["batched_numpy"], values["loop"], rtol=1e-10)
    return {
        "n_sub": len(like.weight),
        "nwalkers": nwalkers,
        **{f"{k}_walker_evals_per_s": nwalkers / t for k, t in best.items()},
        "speedup": best["loop"] / best["batched"],
        "speedup_batched_numpy": best["loop"] / best["batched_numpy"],
    }


def converged_posterior(data, truth, start: str, seed: int, moves: str) -> dict:
    from sgdstat.fit.likelihood import Likelihood
    from sgdstat.fit.mle import fit_channel
    from sgdstat.posterior.sampler import sample_posterior, settings_from_config

    out = {"moves": moves, "n_samples": len(data)}
    t0 = time.perf_counter()
    if start == "mle":
        params = fit_channel(data, "sgd", "gaussian_cbrt", subsample=5000, seed=seed).params
    else:
        like = Likelihood(data, "sgd", "gaussian_cbrt")
        params = {**truth, "sigma": like.gaussian_sigma(truth)}
    out[f"start_{start}_s"] = time.perf_counter() - t0
    settings = settings_from_config({**DEFAULTS["posterior"], "moves": moves})
    t0, c0 = time.perf_counter(), time.process_time()
    res = sample_posterior(data, "sgd", "gaussian_cbrt", params, seed=seed, **settings)
    out["posterior_s"] = time.perf_counter() - t0
    out["posterior_cpu_s"] = time.process_time() - c0  # one core: CPU time ~ wall when idle
    rep = res.report()
    out.update(
        converged=rep["converged"],
        reason=rep["reason"],
        nsteps=rep["diagnostics"]["nsteps"],
        tau_max=max(rep["diagnostics"]["tau"].values()),
        scale=rep["scale"],
        n_sub=rep["n_sub"],
    )
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--material", default="red-plastic")
    ap.add_argument("--grid", type=int, nargs=3, default=[90, 90, 180])
    ap.add_argument("--n-sub", type=int, default=DEFAULTS["posterior"]["subsample"])
    ap.add_argument("--nwalkers", type=int, default=DEFAULTS["posterior"]["nwalkers"])
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--start", choices=["mle", "truth"], default="truth")
    ap.add_argument("--skip-posterior", action="store_true")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--moves", nargs="+", default=["de", "laplace"],
                    help="sampler moves to time, the first being the baseline")
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore", FutureWarning)
    data, truth = synthetic_channel(args.material, args.grid, args.seed)
    result = {"grid": args.grid, "material": args.material}
    # emcee's red-blue moves evaluate half of the ensemble per call
    result["throughput"] = [throughput(data, args.n_sub, nw, args.repeats, args.seed)
                            for nw in (args.nwalkers // 2, args.nwalkers)]
    print(json.dumps(result, indent=1), flush=True)
    if not args.skip_posterior:
        runs = []
        for moves in args.moves:
            runs.append(converged_posterior(data, truth, args.start, args.seed, moves))
            runs[-1]["wall_ratio_to_first"] = runs[-1]["posterior_s"] / runs[0]["posterior_s"]
            print(json.dumps(runs[-1], indent=1), flush=True)


if __name__ == "__main__":
    main()
