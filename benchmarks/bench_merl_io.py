"""Benchmark of MERL file I/O: read time and peak memory of a standard 35 MB file.

Targets (tracker issue 3): reading a 90 x 90 x 180 file takes < 0.5 s and at most 3x the
file size in memory. Also times writing, ``Material.channel`` (geometry, cuts) and the
two reductions.

Usage::

    python benchmarks/bench_merl_io.py [FILE.binary] [--repeat N] [--json]

Without ``FILE`` a file with random values on the standard grid is written to a
temporary folder (and removed afterwards). Timings are wall-clock medians over
``--repeat`` runs (default 5); memory is the ``tracemalloc`` peak of one read (NumPy
reports its buffers to tracemalloc) and the growth of the peak RSS of a fresh Python
process across one read (after its imports).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

from sgdstat.data.dataset import Material
from sgdstat.data.merl_io import INVALID_STORED, MERL_DIMS, read_merl, write_merl
from sgdstat.data.reductions import bin_average, subsample

__all__ = ["random_merl_file", "run", "main"]


def random_merl_file(path: Path, seed: int = 0) -> Path:
    """Write a standard-grid file of log-normal values, 20 % invalid, to ``path``."""
    rng = np.random.default_rng(seed)
    values = rng.lognormal(-3.0, 1.5, size=(3, *MERL_DIMS))
    values[:, rng.random(MERL_DIMS) < 0.2] = INVALID_STORED
    write_merl(path, values)
    return path


def _median_time(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


# VmHWM (Linux) is the high-water mark of this process image; getrusage's ru_maxrss would
# include the parent's RSS at fork time.
_RSS_PROBE = """
import sys
from sgdstat.data.merl_io import read_merl
def hwm():
    with open("/proc/self/status") as fh:
        return next(int(x.split()[1]) for x in fh if x.startswith("VmHWM:")) * 1024
before = hwm()
read_merl(sys.argv[1])
print(hwm() - before)
"""


def _rss_growth_bytes(path: Path) -> int:
    """Peak-RSS growth of a fresh interpreter across one ``read_merl(path)``."""
    proc = subprocess.run(
        [sys.executable, "-c", _RSS_PROBE, str(path)], capture_output=True, text=True, check=True
    )
    return int(proc.stdout)


def run(path: Path, repeat: int = 5) -> dict:
    """Measure everything on ``path``; return a dict of results (seconds, bytes)."""
    size = path.stat().st_size
    tracemalloc.start()
    read_merl(path)
    _, traced_peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    rss_growth = _rss_growth_bytes(path)

    out = dict(file=str(path), file_bytes=size)
    out["read_s"] = _median_time(lambda: read_merl(path), repeat)
    out["read_stored_s"] = _median_time(lambda: read_merl(path, scaled=False), repeat)
    values = read_merl(path)
    with tempfile.TemporaryDirectory() as tmp:
        target = Path(tmp) / "copy.binary"
        out["write_s"] = _median_time(lambda: write_merl(target, values), repeat)
    material = Material.from_file(path)
    out["channel_s"] = _median_time(lambda: material.channel(1), repeat)
    data = material.channel(1)
    out["subsample_20k_s"] = _median_time(lambda: subsample(data, 20_000, seed=0), repeat)
    out["bin_average_2x2x4_s"] = _median_time(lambda: bin_average(data, (2, 2, 4)), repeat)
    out["read_traced_peak_bytes"] = traced_peak
    out["read_traced_peak_over_size"] = traced_peak / size
    out["read_peak_rss_growth_bytes"] = rss_growth
    out["targets_met"] = bool(out["read_s"] < 0.5 and traced_peak <= 3 * size)
    return out


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("file", nargs="?", type=Path, help="MERL file (default: a random one)")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", action="store_true", help="print the results as JSON")
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        path = a.file or random_merl_file(Path(tmp) / "random.binary")
        res = run(path, a.repeat)
    if a.json:
        print(json.dumps(res, indent=2))
    else:
        for k, v in res.items():
            print(f"{k:32s} {v:.4g}" if isinstance(v, float) else f"{k:32s} {v}")
    return 0 if res["targets_met"] else 1


if __name__ == "__main__":
    sys.exit(main())
