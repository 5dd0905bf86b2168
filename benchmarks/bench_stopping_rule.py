"""Replay of the posterior stopping rule on chains a workflow run stored.

Run: ``python benchmarks/bench_stopping_rule.py results/posterior`` (``--every K`` keeps
every K-th chain; ``--baseline-rhat``, ``--baseline-ess``).

Each ``<material>/<channel>/chain.h5`` is read and cut at every chunk boundary (500
steps) as the sampler saw it. The step at which :func:`~sgdstat.posterior.diagnostics.
diagnose` first passes is found for the current :class:`ConvergenceCriteria` defaults
and, in the same run, for the baseline (by default the earlier rule: R-hat < 1.01, ESS >
400). Acceptance is left out of the replay (it is a property of the whole run, not of a
prefix). The current rule also gives up early (:attr:`SamplerConfig.give_up_after`),
the baseline does not. Printed per chain and in total: the steps each rule needs and their ratio,
which is the share of the sampling cost the current rule spends. A chain neither rule
passes within its stored length counts at that length.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import h5py
import numpy as np

from sgdstat.posterior.diagnostics import ConvergenceCriteria, autocorr_times, diagnose
from sgdstat.posterior.ensemble import SamplerConfig, give_up_reason


def stopping_steps(chain, rules: dict, config: SamplerConfig) -> dict:
    """Steps at which each rule of ``rules`` (name: (criteria, give_up_after)) stops the
    sampler, replayed at multiples of ``config.chunk``."""
    names = [f"x{i}" for i in range(chain.shape[2])]
    accept = np.full(chain.shape[1], 0.5)  # inside every acceptance range
    found = {}
    for n in range(config.chunk, chain.shape[0] + 1, config.chunk):
        tau = autocorr_times(chain[:n])
        for key, (crit, give_up_after) in rules.items():
            if key in found:
                continue
            cfg = replace(config, criteria=crit, give_up_after=give_up_after)
            passed = diagnose(chain[:n], accept, names, crit, tau=tau).converged
            if passed or give_up_reason(tau, n, cfg):
                found[key] = n
        if len(found) == len(rules):
            break
    return {key: found.get(key, chain.shape[0]) for key in rules}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("posterior_dir", type=Path)
    parser.add_argument("--every", type=int, default=1)
    parser.add_argument("--baseline-rhat", type=float, default=1.01)
    parser.add_argument("--baseline-ess", type=float, default=400.0)
    args = parser.parse_args()
    current, config = ConvergenceCriteria(), SamplerConfig()
    baseline = replace(current, rhat_max=args.baseline_rhat, ess_min=args.baseline_ess)
    rules = {"current": (current, config.give_up_after), "baseline": (baseline, 1.0)}
    files = sorted(args.posterior_dir.glob("*/*/chain.h5"))[:: args.every]
    if not files:
        raise SystemExit(f"no */*/chain.h5 under {args.posterior_dir}")
    totals = dict.fromkeys(rules, 0)
    print(f"current: R-hat < {current.rhat_max:g}, ESS > {current.ess_min:g}, giving up from "
          f"{config.give_up_after:g} of max_steps {config.max_steps}; baseline: R-hat < "
          f"{args.baseline_rhat:g}, ESS > {args.baseline_ess:g}, no giving up")
    for path in files:
        with h5py.File(path, "r") as f:
            group = f["mcmc"]
            chain = group["chain"][: int(group.attrs["iteration"])]
        steps = stopping_steps(chain, rules, config)
        for key in rules:
            totals[key] += steps[key]
        label = f"{path.parent.parent.name}/{path.parent.name}"
        print(f"{label:40s} current {steps['current']:6d} baseline {steps['baseline']:6d} "
              f"ratio {steps['current'] / steps['baseline']:.2f}")
    print(f"{len(files)} chains: current {totals['current']} steps, baseline "
          f"{totals['baseline']} steps, ratio {totals['current'] / totals['baseline']:.3f}")


if __name__ == "__main__":
    main()
