"""The ``sgdstat`` console script: synth and inspect, and one-line errors for user mistakes."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from sgdstat.cli import command_modules, main
from sgdstat.commands.inspect import incidence_plane
from sgdstat.data.dataset import Material
from sgdstat.data.merl_io import read_merl, write_merl
from sgdstat.data.synth import NoiseModel, synthesize

GRID = ["--grid", "12", "10", "16"]


def _synth(tmp_path, name="s.binary", *extra):
    out = tmp_path / name
    assert main(["synth", "--material", "alum-bronze", "--out", str(out), *GRID, *extra]) == 0
    return out


def _error_line(capsys):
    """The error message: the only stderr line apart from progress lines, and the last."""
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = [line for line in err.strip().splitlines() if "error:" in line]
    assert len(lines) == 1 and err.strip().endswith(lines[0]), err
    return lines[0]


def test_commands_follow_the_module_contract():
    modules = command_modules()
    names = [m.NAME for m in modules]
    assert {"synth", "inspect"} <= set(names)
    for m in modules:
        assert m.__name__ == f"sgdstat.commands.{m.NAME}"
        assert isinstance(m.HELP, str) and m.__doc__
        assert callable(m.add_arguments) and callable(m.run)


def test_synth_matches_library_and_is_seeded(tmp_path, capsys):
    a = _synth(
        tmp_path,
        "a.binary",
        "--seed",
        "4",
        "--noise",
        "student-t",
        "--dof",
        "5",
        "--sigma",
        "0.1",
        "--corr-length",
        "2",
        "--corr-sigma",
        "0.05",
        "--dropout",
        "0.1",
    )
    b = _synth(
        tmp_path,
        "b.binary",
        "--seed",
        "4",
        "--noise",
        "student-t",
        "--dof",
        "5",
        "--sigma",
        "0.1",
        "--corr-length",
        "2",
        "--corr-sigma",
        "0.05",
        "--dropout",
        "0.1",
    )
    assert a.read_bytes() == b.read_bytes()
    noise = NoiseModel(
        kind="student-t", sigma=0.1, dof=5, corr_length=2, corr_sigma=0.05, dropout=0.1
    )
    lib = synthesize("sgd", "alum-bronze", dims=(12, 10, 16), noise=noise, seed=4)
    write_merl(tmp_path / "lib.binary", lib.values)
    assert (tmp_path / "lib.binary").read_bytes() == a.read_bytes()
    err = capsys.readouterr().err
    assert "sgdstat synth: alum-bronze red: evaluating sgd" in err and "wrote" in err


def test_synth_model_choice(tmp_path):
    out = _synth(tmp_path, "g.binary", "--model", "ggx", "--noise", "none")
    lib = synthesize("ggx", "alum-bronze", dims=(12, 10, 16), noise=NoiseModel(kind="none"))
    np.testing.assert_allclose(read_merl(out), lib.values, rtol=1e-15, atol=0)


def test_inspect_json_and_text(tmp_path, capsys):
    path = _synth(tmp_path, "i.binary", "--dropout", "0.3")
    capsys.readouterr()
    assert main(["inspect", str(path), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    values = read_merl(path)
    assert summary["dims"] == [12, 10, 16]
    for c, color in enumerate(("red", "green", "blue")):
        v = values[c][values[c] >= 0]
        s = summary["channels"][color]
        assert s["n_valid"] == v.size
        assert (s["min"], s["max"], s["median"]) == (v.min(), v.max(), np.median(v))
    assert main(["inspect", str(path)]) == 0
    text = capsys.readouterr().out
    assert "12 x 10 x 16" in text
    assert f"{summary['channels']['green']['n_valid']:9d}" in text


def test_inspect_plot_writes_png(tmp_path, capsys):
    path = _synth(tmp_path)
    png = tmp_path / "slices.png"
    assert main(["inspect", str(path), "--plot", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "plotting" in capsys.readouterr().err


def test_incidence_plane_peaks_at_the_mirror_direction():
    # in-plane pairs have phi_d = 0 (mod pi): four phi_d bins are plenty
    m = synthesize(
        "beckmann",
        dict(rho_d=0.05, rho_s=1.0, m=0.03, F0=0.05, F1=0.0),
        dims=(90, 90, 4),
        noise=NoiseModel(kind="none"),
    )
    theta_o, values = incidence_plane(m, theta_i_deg=(0.0, 30.0, 50.0))
    peaks = theta_o[np.nanargmax(values[0], axis=1)]
    np.testing.assert_allclose(peaks, [0.0, 30.0, 50.0], atol=1.0)


def test_inspect_nbrdf_file(nbrdf_merl_dir, capsys):
    assert main(["inspect", str(nbrdf_merl_dir("red-plastic")), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert [summary["channels"][c]["n_valid"] for c in ("red", "green", "blue")] == [1_111_430] * 3


@pytest.mark.parametrize(
    "argv, fault",
    [
        (
            ["synth", "--material", "no-such-material", "--out", "{tmp}/x.binary"],
            "unknown material",
        ),
        (
            ["synth", "--material", "nickel", "--out", "{tmp}/x.binary", "--noise", "student-t"],
            "dof",
        ),
        (
            ["synth", "--material", "nickel", "--out", "{tmp}/x.binary", "--corr-length", "3"],
            "together",
        ),
        (
            ["synth", "--material", "nickel", "--out", "{tmp}/x.binary", "--dropout", "1.5"],
            "dropout",
        ),
        (["synth", "--material", "nickel", "--out", "{tmp}/x.binary", "--sigma", "-1"], "sigma"),
        (
            ["synth", "--material", "nickel", "--out", "{tmp}/x.binary", "--grid", "0", "4", "4"],
            "grid",
        ),
        (["synth", "--material", "nickel", "--out", "{tmp}/x.binary", "--dof", "3"], "student-t"),
        (
            ["synth", "--material", "nickel", "--out", "{tmp}/missing/x.binary", *GRID],
            "output folder does not exist",
        ),
        (["inspect", "{tmp}/nope.binary"], "No such file"),
        (["inspect", "{tmp}"], "directory"),
        (["inspect", "{tmp}/empty.binary"], "empty"),
        (["inspect", "{tmp}/truncated.binary"], "shorter than its header"),
    ],
)
def test_user_mistakes_give_one_line_and_nonzero_exit(tmp_path, capsys, argv, fault):
    (tmp_path / "empty.binary").write_bytes(b"")
    (tmp_path / "truncated.binary").write_bytes(np.array([4, 4, 4], "<i4").tobytes() + b"\0" * 80)
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    assert main(argv) == 1
    line = _error_line(capsys)
    assert line.startswith(f"sgdstat {argv[0]}: error: ")
    assert fault in line
    if argv[0] == "inspect" and "binary" in argv[1]:
        assert argv[1].rsplit("/", 1)[-1] in line


def test_bad_options_exit_2_with_one_line(capsys):
    with pytest.raises(SystemExit) as info:
        main(["synth", "--material", "nickel"])
    assert info.value.code == 2
    assert "--out" in _error_line(capsys)
    with pytest.raises(SystemExit) as info:
        main(["frobnicate"])
    assert info.value.code == 2
    assert "invalid choice" in _error_line(capsys)


def test_console_script_in_a_subprocess(tmp_path):
    bad = tmp_path / "bad.binary"
    bad.write_bytes(b"not a merl file")
    proc = subprocess.run(
        [sys.executable, "-m", "sgdstat.cli", "inspect", str(bad)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 1
    assert proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert "bad.binary" in proc.stderr and "not a MERL" in proc.stderr


def test_material_round_trip_via_cli_files(tmp_path):
    path = _synth(tmp_path, "r.binary", "--noise", "none")
    m = Material.from_file(path)
    assert m.name == "r" and m.dims == (12, 10, 16)
