"""The workflow of two (or more) commits side by side: job-seconds per rule and their ratio.

Each commit is unpacked into its own temporary folder (``git archive``; the current code
is the working tree's tracked and untracked, not ignored files) and every run of a
commit imports that folder's code: ``PYTHONPATH`` points at it, which Python searches
before the editable install of the venv (every process starts in its run folder, so the
current directory cannot shadow it; the script checks ``sgdstat.__file__`` of each folder
before it runs). The runs use this venv's Python, Snakemake and dependencies,
``snakemake -s <folder>/Snakefile --directory <run folder>``, each into a fresh results
folder, with the same overrides (materials, grid, source: a ``--configfile``; ``--config``
extras) on top of each commit's own ``config/config.yaml``; each commit's default
profile applies.
Runs alternate (old, new, new, old, ... for ``--runs 2``) so that a drift of the
machine's load hits both alike.

Caches: the compiled kernels and the G1 table live in ``$SGDSTAT_CACHE_DIR``; every
commit gets its own empty cache folder, warmed by one untimed run of its own tiny CI
configuration (``.test/config.yaml``) before the timed runs, so each timed run finds
warm caches, as a run on a machine that has run the workflow before does (the
one-time build of kernels and table is not timed). Matplotlib's font cache and the
operating system's file cache are shared and warm for both.

Runs use ``--keep-going``: a failed job is reported (its rule, per run) and the others
still run and count. Job-seconds are Snakemake's ``benchmark:`` files
(``results/benchmarks/<rule>/*.tsv``, column ``s``: wall seconds of each job; ``cpu_time``
is summed too). Rules without a ``benchmark:`` directive are not counted; the wall time
of the whole run is. Input data:
with ``--source merl`` both read the same files; with synthetic data each commit makes
its own, and the script says whether they are byte-identical.

Usage::

    OMP_NUM_THREADS=1 python benchmarks/bench_workflow.py --baseline 8a26397 \
        --materials brass,aluminium --grid full [--runs 2] [--cores 2]
    python benchmarks/bench_workflow.py --baseline 8a26397 --source merl \
        --merl-dir /tmp/nbrdf_full --materials all --grid file

``--grid``: ``default`` (each commit's config), ``full`` (90 90 180), ``N,N,N``, or ``file``
(MERL files: the file's own grid, the only choice with ``--source merl``). ``--baseline``
may be given more than once; ratios are against the first. ``--config KEY=VALUE`` adds a
Snakemake ``--config`` item for every commit. ``--json FILE`` writes the numbers.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

__all__ = ["unpack", "run_workflow", "job_seconds", "main"]

REPO = Path(__file__).resolve().parent.parent


def _git(*args, cwd=REPO) -> str:
    return subprocess.run(["git", *args], cwd=cwd, check=True, capture_output=True,
                          text=True).stdout.strip()


def unpack(commit: str | None, dest: Path) -> str:
    """Write the files of ``commit`` (None: the working tree) to ``dest``; returns a label.

    The working tree contributes its tracked files as they are on disk and its untracked
    files that ``.gitignore`` does not exclude.
    """
    dest.mkdir(parents=True)
    if commit is not None:
        archive = subprocess.run(["git", "archive", commit], cwd=REPO, check=True,
                                 capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)
        return _git("rev-parse", "--short", commit)
    names = _git("ls-files", "--cached", "--others", "--exclude-standard", "-z").split("\0")
    for name in filter(None, names):
        src = REPO / name
        if src.is_file():
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / name)
    dirty = _git("status", "--porcelain", "--untracked-files=no")
    return _git("rev-parse", "--short", "HEAD") + ("+dirty" if dirty else "")


def _env(tree: Path, cache: Path) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree), SGDSTAT_CACHE_DIR=str(cache))
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        env[var] = "1"
    return env


def _check_import(tree: Path, env: dict) -> None:
    found = subprocess.run([sys.executable, "-c", "import sgdstat; print(sgdstat.__file__)"],
                           env=env, cwd=tree, check=True, capture_output=True,
                           text=True).stdout.strip()
    if not Path(found).resolve().is_relative_to(tree.resolve()):
        raise RuntimeError(f"{tree}: sgdstat is imported from {found}, not from this folder")


def run_workflow(tree: Path, rundir: Path, cache: Path, config: list[str], *, cores: int,
                 configfile: Path | None = None, log: Path) -> tuple[float, list[str]]:
    """One Snakemake run of ``tree``'s workflow in ``rundir`` (``--keep-going``).

    Returns
    -------
    wall : float
        Seconds of the whole run.
    failed : list of str
        Rules of the jobs that failed (``Error in rule X`` of the log), each once.

    Raises
    ------
    RuntimeError
        If Snakemake fails without naming a failed job (its log is named).
    """
    rundir.mkdir(parents=True, exist_ok=True)
    cmd = [sys.executable, "-m", "snakemake", "-s", str(tree / "Snakefile"), "--directory",
           str(rundir), "--cores", str(cores), "--keep-going"]
    if configfile is not None:
        cmd += ["--configfile", str(configfile)]
    if config:
        cmd += ["--config", *config]
    start = time.perf_counter()
    with open(log, "w") as fh:
        done = subprocess.run(cmd, env=_env(tree, cache), cwd=rundir, stdout=fh,
                              stderr=subprocess.STDOUT)
    wall = time.perf_counter() - start
    failed = sorted(set(re.findall(r"^Error in rule (\w+):", log.read_text(), re.M)))
    if done.returncode != 0 and not failed:
        raise RuntimeError(f"snakemake failed in {rundir} (exit {done.returncode}); see {log}")
    return wall, failed


def job_seconds(rundir: Path) -> dict:
    """``{rule: {"jobs", "s", "cpu"}}`` summed over ``results/benchmarks/**.tsv``."""
    out: dict = {}
    root = rundir / "results" / "benchmarks"
    for path in sorted(root.rglob("*.tsv")):
        rule = path.relative_to(root).parts[0].removesuffix(".tsv")
        with open(path) as fh:
            rows = list(csv.DictReader(fh, delimiter="\t"))
        entry = out.setdefault(rule, {"jobs": 0, "s": 0.0, "cpu": 0.0})
        for row in rows:
            entry["jobs"] += 1
            entry["s"] += float(row["s"])
            entry["cpu"] += float(row.get("cpu_time") or "nan")
    return out


def _data_digest(rundir: Path) -> str:
    digest = hashlib.sha256()
    for path in sorted((rundir / "results" / "data").glob("*.binary")):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def _load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def _failures(failed) -> str:
    return f"; FAILED jobs of rules {', '.join(failed)}" if failed else ""


def _overrides(args) -> dict:
    """The config keys set for every commit (a config file: Snakemake's ``--config``
    reads nested values as strings, which the schema rejects)."""
    out = {}
    if args.source == "merl":
        out.update(source="merl", merl_dir=str(Path(args.merl_dir).resolve()))
    if args.materials != "default":
        out["materials"] = "all" if args.materials == "all" else args.materials.split(",")
    if args.grid not in ("default", "file"):
        grid = [90, 90, 180] if args.grid == "full" else [int(v) for v in args.grid.split(",")]
        out["synthetic"] = {"grid": grid}
    return out


def _table(labels, results, n_materials) -> str:
    """Mean job-seconds per material of each rule, per label, and the ratio to the first."""
    rules = sorted({r for runs in results.values() for res in runs for r in res["rules"]})
    base = labels[0]

    def mean(label, rule, key="s"):
        runs = results[label]
        return sum(res["rules"].get(rule, {}).get(key, 0.0) for res in runs) / len(runs)

    head = f"{'rule':<16}" + "".join(f"{lab:>22}" for lab in labels)
    head += "".join(f"{'ratio ' + lab:>22}" for lab in labels[1:])
    lines = ["job-seconds per material (mean over runs; min-max of the runs in brackets)",
             head]
    for rule in [*rules, "TOTAL", "wall (run)"]:
        cells, means = [], []
        for lab in labels:
            runs = results[lab]
            if rule == "TOTAL":
                vals = [sum(e["s"] for e in res["rules"].values()) for res in runs]
            elif rule == "wall (run)":
                vals = [res["wall"] for res in runs]
            else:
                vals = [res["rules"].get(rule, {}).get("s", 0.0) for res in runs]
            div = 1.0 if rule == "wall (run)" else n_materials
            m = sum(vals) / len(vals) / div
            means.append(m)
            cells.append(f"{m:9.2f} [{min(vals) / div:.1f}-{max(vals) / div:.1f}]")
        ratios = [f"{(m / means[0]) if means[0] else float('nan'):22.3f}" for m in means[1:]]
        lines.append(f"{rule:<16}" + "".join(f"{c:>22}" for c in cells) + "".join(ratios))
    lines.append(f"(ratios: each column / {base}; 'wall (run)' is seconds per run, not per "
                 "material)")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--baseline", action="append", required=True,
                    help="commit to compare with (repeatable)")
    ap.add_argument("--materials", default="default",
                    help="comma-separated names, 'all', or 'default' (each commit's config)")
    ap.add_argument("--grid", default="default", help="default, full, N,N,N or file")
    ap.add_argument("--source", choices=("synthetic", "merl"), default="synthetic")
    ap.add_argument("--merl-dir", help="folder of .binary files (--source merl)")
    ap.add_argument("--runs", type=int, default=2, help="timed runs of each commit")
    ap.add_argument("--cores", type=int, default=2)
    ap.add_argument("--config", action="append", default=[], metavar="KEY=VALUE",
                    help="extra snakemake --config item for every commit (repeatable)")
    ap.add_argument("--workdir", default=None, help="parent of the temporary folder")
    ap.add_argument("--keep", action="store_true", help="keep the run folders")
    ap.add_argument("--json", help="write the per-run numbers to this file")
    args = ap.parse_args(argv)
    if args.source == "merl" and not args.merl_dir:
        ap.error("--source merl needs --merl-dir")
    if args.source == "merl" and args.grid not in ("default", "file"):
        ap.error("--grid applies to synthetic data only (MERL files have their own grid)")
    if args.runs < 1:
        ap.error("--runs must be at least 1")

    work = Path(tempfile.mkdtemp(prefix="bench_workflow_", dir=args.workdir))
    print(f"work folder {work}", flush=True)
    try:
        trees = {}
        for i, commit in enumerate([*args.baseline, None]):
            tree = work / f"code{i}"
            label = unpack(commit, tree)
            label = label if commit is not None else f"new {label}"
            cache = work / f"cache{i}"
            _check_import(tree, _env(tree, cache))
            trees[label] = (tree, cache)
        labels = list(trees)
        overrides = _overrides(args)
        configfile = work / "overrides.yaml"
        configfile.write_text(json.dumps(overrides))  # JSON is YAML
        print(f"config: {json.dumps(overrides)} {' '.join(args.config)}; cores {args.cores}",
              flush=True)
        for label, (tree, cache) in trees.items():
            t, failed = run_workflow(tree, work / f"warmup-{tree.name}", cache, [],
                                     cores=args.cores,
                                     configfile=tree / ".test" / "config.yaml",
                                     log=work / f"warmup-{tree.name}.log")
            print(f"warm-up {label}: {t:.0f} s" + _failures(failed), flush=True)
            if not args.keep:
                shutil.rmtree(work / f"warmup-{tree.name}")
        results = {label: [] for label in labels}
        for r in range(args.runs):
            for label in (labels if r % 2 == 0 else labels[::-1]):
                tree, cache = trees[label]
                rundir = work / f"run{r}-{tree.name}"
                load0 = _load()
                wall, failed = run_workflow(tree, rundir, cache, args.config,
                                            cores=args.cores, configfile=configfile,
                                            log=work / f"run{r}-{tree.name}.log")
                rules = job_seconds(rundir)
                n_mat = max((e["jobs"] for k, e in rules.items() if k == "fit"), default=1)
                results[label].append({"wall": wall, "rules": rules, "load": [load0, _load()],
                                       "materials": n_mat, "data": _data_digest(rundir),
                                       "failed": failed})
                print(f"run {r} {label}: {wall:.0f} s wall, "
                      f"{sum(e['s'] for e in rules.values()):.0f} job-s, load {load0} -> "
                      f"{_load()}" + _failures(failed), flush=True)
                if not args.keep:
                    shutil.rmtree(rundir)
        n_materials = results[labels[0]][0]["materials"]
        print()
        print(_table(labels, results, n_materials))
        digests = {lab: {res["data"] for res in runs} for lab, runs in results.items()}
        same = len(set().union(*digests.values())) == 1
        print(f"materials: {n_materials}; input data of every run "
              + ("byte-identical" if same else f"differ between commits: {digests}")
              + (" (MERL files of --merl-dir)" if args.source == "merl" else ""))
        if args.json:
            Path(args.json).write_text(json.dumps(
                {"labels": labels, "config": overrides, "extra": args.config,
                 "cores": args.cores,
                 "results": results}, indent=1))
    finally:
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
