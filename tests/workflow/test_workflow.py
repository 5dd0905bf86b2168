"""The Snakemake workflow run for real on tiny synthetic data, in temporary folders.

Every run uses ``snakemake -s <repo>/Snakefile -d <tmp>`` so results land in the test's
folder, never in the checkout.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from sgdstat.merl_io import write_merl
from sgdstat.synth import NoiseModel, synthesize

REPO = Path(__file__).resolve().parents[2]
SNAKEMAKE = [sys.executable, "-m", "snakemake", "-s", str(REPO / "Snakefile")]
GRID = (10, 10, 20)


def run(workdir: Path, *args: str, check: bool = True) -> subprocess.CompletedProcess:
    """Run snakemake in ``workdir``; return the finished process (stdout+stderr merged)."""
    proc = subprocess.run(
        [*SNAKEMAKE, "-d", str(workdir), "--cores", "2", *args],
        capture_output=True,
        text=True,
        timeout=900,
    )
    if check and proc.returncode != 0:
        raise AssertionError(f"snakemake failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}")
    return proc


def write_config(path: Path, **overrides) -> Path:
    config = {
        "source": "synthetic",
        "materials": ["green-plastic"],
        "synthetic": {"grid": list(GRID)},
        "fit": {"models": ["beckmann"], "subsample": 0},
    }
    config.update(overrides)
    path.write_text(yaml.safe_dump(config))
    return path


def merl_folder(root: Path) -> Path:
    """A folder with two good tiny MERL files and one corrupt one."""
    folder = root / "merl"
    folder.mkdir()
    for i, name in enumerate(["green-plastic", "red-fabric"]):
        m = synthesize("sgd", name, dims=GRID,
                       noise=NoiseModel(kind="lognormal", sigma=0.05), seed=i)
        write_merl(folder / f"{name}.binary", m.values)
    good = (folder / "green-plastic.binary").read_bytes()
    (folder / "broken.binary").write_bytes(good[: len(good) // 2])
    return folder


def test_bad_config_key_is_named(tmp_path):
    cfg = write_config(tmp_path / "c.yaml", bogus_key=1)
    proc = run(tmp_path, "--configfile", str(cfg), "-n", check=False)
    assert proc.returncode != 0
    assert "bogus_key" in proc.stdout + proc.stderr


def test_bad_config_value_is_named(tmp_path):
    cfg = write_config(tmp_path / "c.yaml", fit={"likelihood": "laplace"})
    proc = run(tmp_path, "--configfile", str(cfg), "-n", check=False)
    assert proc.returncode != 0
    assert "laplace" in proc.stdout + proc.stderr


def test_missing_merl_material_is_named(tmp_path):
    folder = tmp_path / "empty"
    folder.mkdir()
    cfg = write_config(
        tmp_path / "c.yaml", source="merl", merl_dir=str(folder), materials=["chrome"]
    )
    proc = run(tmp_path, "--configfile", str(cfg), "-n", check=False)
    assert proc.returncode != 0
    assert "chrome" in proc.stdout + proc.stderr


def test_default_profile_is_loaded(tmp_path):
    """profiles/default (keep-going, rerun-incomplete, the job-rate limit) applies to
    every run, from any working directory, without a --profile option."""
    cfg = write_config(tmp_path / "c.yaml")
    proc = run(tmp_path, "--configfile", str(cfg), "-n")
    out = proc.stdout + proc.stderr
    assert re.search(r"Using workflow specific profile \S*profiles/default for", out), out


def test_slurm_profile_dry_run(tmp_path):
    cfg = write_config(tmp_path / "c.yaml")
    proc = run(
        tmp_path, "--configfile", str(cfg), "--profile", str(REPO / "workflow/profiles/slurm"), "-n"
    )
    assert "posterior" in proc.stdout and "fit" in proc.stdout


def test_corrupt_file_fails_only_its_material(tmp_path):
    folder = merl_folder(tmp_path)
    cfg = write_config(tmp_path / "c.yaml", source="merl", merl_dir=str(folder), materials="all")
    targets = [f"results/fits/beckmann/{m}.json" for m in ("broken", "green-plastic", "red-fabric")]
    proc = run(tmp_path, *targets, "--keep-going", "--configfile", str(cfg), check=False)
    assert proc.returncode != 0
    assert not (tmp_path / targets[0]).exists()
    for target in targets[1:]:
        fit = json.loads((tmp_path / target).read_text())
        assert set(fit["channels"]) == {"red", "green", "blue"}
    log = (tmp_path / "logs/check_data/broken.log").read_text()
    assert "MerlFormatError" in log and "broken.binary" in log
    log = (tmp_path / "logs/fit/green-plastic.log").read_text()  # the library's progress
    assert "INFO sgdstat.pipeline: green-plastic blue: fitting beckmann to" in log, log


def test_rerun_redoes_only_unfinished_jobs(tmp_path):
    folder = merl_folder(tmp_path)
    (folder / "broken.binary").unlink()
    cfg = write_config(tmp_path / "c.yaml", source="merl", merl_dir=str(folder), materials="all")
    targets = [f"results/fits/beckmann/{m}.json" for m in ("green-plastic", "red-fabric")]
    run(tmp_path, *targets, "--configfile", str(cfg))
    (tmp_path / targets[1]).unlink()  # as if the run had been interrupted before this job
    dry = run(tmp_path, *targets, "-n", "--configfile", str(cfg)).stdout
    assert "material=red-fabric" in dry and "material=green-plastic" not in dry


def test_materials_run_depth_first(tmp_path):
    """Rule priorities (workflow/rules/common.smk) finish a material's chain before the
    next material starts: on one core, the first material is fitted before the second
    one's data check."""
    folder = merl_folder(tmp_path)
    (folder / "broken.binary").unlink()
    cfg = write_config(tmp_path / "c.yaml", source="merl", merl_dir=str(folder), materials="all")
    targets = [f"results/fits/beckmann/{m}.json" for m in ("green-plastic", "red-fabric")]
    proc = run(tmp_path, *targets, "--configfile", str(cfg), "--cores", "1")
    order = re.findall(r"^(?:local)?rule (\w+):\n(?:.*\n)*?\s+wildcards: material=([\w-]+)",
                       proc.stdout + proc.stderr, flags=re.MULTILINE)
    assert [rule for rule, _ in order] == ["check_data", "fit", "check_data", "fit"], order
    assert order[0][1] == order[1][1] != order[2][1] == order[3][1]


def test_two_runs_give_identical_tables(tmp_path):
    """The same config gives byte-identical tables (every random step is seeded)."""
    config = {
        "materials": ["green-plastic"],
        "synthetic": {"grid": [8, 8, 16]},
        "fit": {"models": ["sgd", "ggx"], "subsample": 0},
        "posterior": {"nwalkers": 16, "max_steps": 1500, "subsample": 0},
        "g1": {"draws": 20},
        "render": {"enabled": False},
    }
    tables = ["sgd_params.csv", "g1_params.csv", "ggx_params.csv", "model_comparison.csv"]
    outputs = []
    for name in ("a", "b"):
        workdir = tmp_path / name
        workdir.mkdir()
        cfg = workdir / "config.yaml"
        cfg.write_text(yaml.safe_dump(config))
        run(workdir, *(f"results/tables/{t}" for t in tables), "--configfile", str(cfg))
        outputs.append([(workdir / "results" / "tables" / t).read_bytes() for t in tables])
    for table, first, second in zip(tables, *outputs, strict=True):
        assert first == second, f"{table} differs between two runs of the same config"


def _slurm_partition_up(partition: str) -> bool:
    """Whether a SLURM cluster answers with ``partition`` up."""
    if shutil.which("sinfo") is None:
        return False
    proc = subprocess.run(["sinfo", "-h", "-p", partition, "-o", "%a"], capture_output=True,
                          text=True, timeout=30)
    return proc.returncode == 0 and "up" in proc.stdout


@pytest.mark.slow
@pytest.mark.cluster
def test_slurm_run_gives_the_local_tables(tmp_path):
    """The tiny config (``.test/config.yaml``) submitted through the SLURM profile to a real
    cluster (``tests/cluster/slurm_up.sh``: partition ``debug``, no accounting) writes the
    same tables, byte for byte, as a local run. About 4 minutes on 2 cores."""
    if not _slurm_partition_up("debug"):
        pytest.skip("no SLURM partition 'debug' (bash tests/cluster/slurm_up.sh brings one up)")
    config = str(REPO / ".test" / "config.yaml")
    local, slurm = tmp_path / "local", tmp_path / "slurm"
    local.mkdir()
    slurm.mkdir()
    run(local, "--configfile", config)
    proc = run(slurm, "--configfile", config, "--profile", str(REPO / "workflow/profiles/slurm"),
               "--default-resources", "slurm_partition=debug", "--slurm-no-account",
               "--slurm-status-command", "squeue", "--slurm-init-seconds-before-status-checks", "5")
    log = proc.stdout + proc.stderr
    submitted = re.findall(r"has been submitted with SLURM jobid (\d+)", log)
    jobs = re.search(r"^total\s+(\d+)$", log, flags=re.MULTILINE)
    assert jobs and len(submitted) == int(jobs.group(1)) - 1, log  # every job but `all`
    ours, theirs = (sorted((d / "results" / "tables").iterdir()) for d in (local, slurm))
    assert ours and [p.name for p in ours] == [p.name for p in theirs]
    for mine, other in zip(ours, theirs, strict=True):
        assert other.read_bytes() == mine.read_bytes(), f"{mine.name} differs"
