"""``sgdstat export``: the written files and one-line errors naming the bad input."""

import json

import pytest

from sgdstat.cli import main
from sgdstat.data.reference import CHANNELS, published_g1, published_params
from sgdstat.export.bbm import bagher_line
from sgdstat.export.mitsuba import mitsuba_xml

MATERIAL = "alum-bronze"


@pytest.fixture()
def inputs(tmp_path):
    g1 = published_g1()
    (tmp_path / "g1").mkdir()
    for c in CHANNELS:
        row = g1[(g1.material == MATERIAL) & (g1.channel == c)].iloc[0]
        point = {k: float(row[k]) for k in ("lambda", "c", "k", "theta0")}
        (tmp_path / "g1" / f"{c}.json").write_text(json.dumps({"point": point}))
    sgd = {c: published_params(MATERIAL, c) for c in CHANNELS}
    ggx = {c: {"rho_d": p["rho_d"], "rho_s": p["rho_s"], "alpha": p["alpha"] ** 0.5,
               "F0": p["F0"], "F1": p["F1"]} for c, p in sgd.items()}
    for model, params in (("sgd", sgd), ("ggx", ggx)):
        fit = {"material": MATERIAL, "model": model, "kind": "gaussian_cbrt",
               "channels": {c: {"params": p} for c, p in params.items()}}
        (tmp_path / f"{model}.json").write_text(json.dumps(fit))
    return tmp_path, sgd, ggx


def test_bbm_and_mitsuba_files(inputs):
    root, sgd, ggx = inputs
    args = ["export", "--out", str(root / "out"), "--format", "bbm,mitsuba",
            "--fit", str(root / "sgd.json"), "--fit", str(root / "ggx.json"), "--g1",
            str(root / "g1")]
    assert main(args) == 0
    lines = (root / "out" / f"{MATERIAL}.fit").read_text().splitlines()
    assert lines[0].startswith("# sgdstat") and len(lines) == 2
    points = [json.loads((root / "g1" / f"{c}.json").read_text())["point"] for c in CHANNELS]
    assert lines[1] == bagher_line(MATERIAL, [sgd[c] for c in CHANNELS], points)
    xml = (root / "out" / f"{MATERIAL}_ggx.xml").read_text()
    assert xml == mitsuba_xml(MATERIAL, "ggx", ggx)


def _error(capsys, *args):
    assert main(["export", *args]) == 1
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith("sgdstat export: error: "), err
    return err


def test_errors_are_one_line_naming_the_input(inputs, capsys):
    root, _, _ = inputs
    out = ["--out", str(root / "out")]
    assert "unknown obj" in _error(capsys, *out, "--format", "bbm,obj")
    missing = root / "nope.json"
    assert f"{missing}: No such file" in _error(capsys, *out, "--fit", str(missing))
    bad = root / "bad.json"
    bad.write_text("{")
    assert f"{bad}: not a JSON file" in _error(capsys, *out, "--fit", str(bad))
    assert "needs an SGD --fit and --g1" in _error(
        capsys, *out, "--format", "bbm", "--fit", str(root / "sgd.json"))
    (root / "g1" / "blue.json").write_text("{}")
    assert f"{root / 'g1' / 'blue.json'}: no point" in _error(
        capsys, *out, "--format", "bbm", "--fit", str(root / "sgd.json"), "--g1",
        str(root / "g1"))
    assert "needs a Beckmann or GGX --fit" in _error(
        capsys, *out, "--format", "mitsuba", "--fit", str(root / "sgd.json"))
    assert "needs --posterior and --data" in _error(
        capsys, *out, "--format", "idata", "--fit", str(root / "sgd.json"))
    assert "--draws must be >= 1" in _error(capsys, *out, "--draws", "0")
