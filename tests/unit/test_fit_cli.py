"""``sgdstat fit``: JSON output with objective_at_published, channel parsing, bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sgdstat.cli import main
from sgdstat.commands import UserError
from sgdstat.commands.fit import parse_channels
from sgdstat.merl_io import write_merl
from sgdstat.synth import NoiseModel, material_params, synthesize

DIMS = (10, 10, 20)


def test_fit_writes_json_with_published_objective(tmp_path, capsys):
    mat = synthesize("sgd", material_params("sgd", "alum-bronze"), dims=DIMS,
                     noise=NoiseModel(kind="lognormal", sigma=0.03), seed=4)
    path = tmp_path / "alum-bronze.binary"
    write_merl(path, mat.values)
    out = tmp_path / "fit.json"
    rc = main(["fit", str(path), "--model", "beckmann", "--out", str(out), "--channels", "g,b",
               "--subsample", "0"])
    assert rc == 0
    doc = json.loads(out.read_text())
    assert doc["material"] == "alum-bronze" and doc["model"] == "beckmann"
    assert list(doc["channels"]) == ["green", "blue"]
    for entry in doc["channels"].values():
        assert entry["success"] and set(entry["params"]) == {"rho_d", "rho_s", "m", "F0", "F1",
                                                             "sigma"}
        assert np.isfinite(entry["objective_at_published"])
        assert set(entry["std_errors"]) == set(entry["params"])
    assert "wrote" in capsys.readouterr().err


def _unpublished_ggx_file(tmp_path):
    """A noisy GGX material whose name is not in the published table, written as MERL."""
    mat = synthesize("ggx", {"rho_d": 0.1, "rho_s": 0.3, "alpha": 0.2, "F0": 0.05, "F1": 0.0},
                     dims=DIMS, noise=NoiseModel(kind="lognormal", sigma=0.03), seed=1)
    path = tmp_path / "my-sample.binary"
    write_merl(path, mat.values)
    return path


def test_unpublished_material_has_no_published_objective(tmp_path):
    path = _unpublished_ggx_file(tmp_path)
    out = tmp_path / "fit.json"
    assert main(["fit", str(path), "--model", "ggx", "--out", str(out), "--channels", "red",
                 "--no-laplace", "--subsample", "0"]) == 0
    entry = json.loads(out.read_text())["channels"]["red"]
    assert "objective_at_published" not in entry and entry["covariance"] is None


@pytest.mark.parametrize("engine", ["symbolic", "compiled"])
def test_engine_option_is_used_and_recorded(tmp_path, engine):
    from sgdstat.fit.kernel import compiler

    if engine == "compiled" and compiler() is None:
        pytest.skip("needs a C compiler")
    path = _unpublished_ggx_file(tmp_path)
    out = tmp_path / "fit.json"
    assert main(["fit", str(path), "--model", "ggx", "--out", str(out), "--channels", "g",
                 "--no-laplace", "--engine", engine]) == 0
    assert json.loads(out.read_text())["channels"]["green"]["extra"]["engine"] == engine


def test_all_zero_channel_is_a_one_line_error(tmp_path, capsys):
    mat = synthesize("ggx", {"rho_d": 0.1, "rho_s": 0.3, "alpha": 0.2, "F0": 0.05, "F1": 0.0},
                     dims=DIMS, noise=NoiseModel(kind="none"))
    values = mat.values.copy()
    values[1][values[1] >= 0] = 0.0
    path = tmp_path / "dark.binary"
    write_merl(path, values)
    rc = main(["fit", str(path), "--model", "ggx", "--out", str(tmp_path / "x.json"),
               "--channels", "g"])
    err = capsys.readouterr().err
    assert rc == 1 and err.count("\n") == 1
    assert "'dark'" in err and "green" in err and "zero" in err


def test_parse_channels():
    assert parse_channels("r,g,b") == [0, 1, 2]
    assert parse_channels("blue, red,red") == [2, 0]
    with pytest.raises(UserError, match="unknown channel"):
        parse_channels("r,x")


def test_sample_writes_the_posterior_rule_files(tmp_path, capsys):
    """``sgdstat sample`` runs the workflow's posterior builder on a fitted file."""
    path = _unpublished_ggx_file(tmp_path)
    fit = tmp_path / "fit.json"
    assert main(["fit", str(path), "--model", "ggx", "--out", str(fit), "--channels", "r",
                 "--subsample", "0"]) == 0
    out = tmp_path / "post"
    assert main(["sample", str(path), "--fit", str(fit), "--out", str(out)]) == 0
    folder = out / "red"
    assert {p.name for p in folder.iterdir()} == {"chain.h5", "diagnostics.json", "idata.nc",
                                                  "summary.csv"}
    report = json.loads((folder / "diagnostics.json").read_text())
    assert report["model"] == "ggx" and report["scale"]["method"] == "sandwich"
    assert report["exactness"]["passed"]
    assert "exactness" in capsys.readouterr().err
    assert main(["sample", str(path), "--fit", str(fit), "--out", str(out), "--channels",
                 "g"]) == 1  # not fitted: a one-line error
    assert "no fit of channel(s) green" in capsys.readouterr().err
