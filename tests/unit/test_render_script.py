"""The Snakemake render script end to end, with a stand-in ``snakemake`` object."""

import csv
import json
import runpy
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from sgdstat.data.merl_io import bin_angles, write_merl
from sgdstat.models.cook_torrance import brdf

SCRIPT = Path(__file__).resolve().parents[2] / "workflow" / "scripts" / "render.py"
CHANNELS = ("red", "green", "blue")
SGD = [dict(rho_d=0.1, rho_s=0.2 + 0.05 * c, alpha=0.05, p=0.5, F0=0.5, F1=0.0) for c in range(3)]
GGX = [dict(rho_d=0.1, rho_s=0.2 + 0.05 * c, alpha=0.1, F0=0.5, F1=0.0) for c in range(3)]


def _fit_file(path, model, params):
    fit = {
        "model": model,
        "channels": {c: {"params": p} for c, p in zip(CHANNELS, params, strict=True)},
    }
    path.write_text(json.dumps(fit))
    return str(path)


def test_render_script_writes_images_and_stats(tmp_path, monkeypatch):
    dims = (12, 12, 24)
    th, td, pd = np.meshgrid(*bin_angles(dims), indexing="ij")
    write_merl(tmp_path / "m.binary", np.stack([brdf("sgd", p, th, td, pd) for p in SGD]))
    summaries = []
    for c, p in enumerate(SGD):
        path = tmp_path / f"summary_{c}.csv"
        path.write_text("parameter,mean\n" + "".join(f"{k},{v}\n" for k, v in p.items()))
        summaries.append(str(path))
    smk = SimpleNamespace(
        input=SimpleNamespace(
            data=str(tmp_path / "m.binary"),
            fits=[
                _fit_file(tmp_path / "sgd.json", "sgd", SGD),
                _fit_file(tmp_path / "ggx.json", "ggx", GGX),
            ],
            summaries=summaries,
        ),
        params=SimpleNamespace(render=dict(enabled=True, size=16, spp=4, lighting="sky", seed=1,
                                           engine="auto")),
        output=SimpleNamespace(
            stats=str(tmp_path / "delta_e.csv"), images=str(tmp_path / "images")
        ),
        log=[str(tmp_path / "render.log")],
        wildcards=SimpleNamespace(material="m"),
        config={"posterior": {"model": "sgd"}},
    )
    monkeypatch.setattr(sys, "stderr", sys.stderr)  # the script redirects stderr to its log
    runpy.run_path(str(SCRIPT), init_globals={"snakemake": smk})
    with open(tmp_path / "delta_e.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["model"] for r in rows] == ["sgd", "ggx", "sgd_posterior_mean"]
    assert all(r["material"] == "m" for r in rows)
    names = {p.name for p in (tmp_path / "images").iterdir()}
    assert {"data.png", "sgd.png", "ggx.png", "sgd_posterior_mean_delta_e.png"} <= names
    assert "mean Delta E" in (tmp_path / "render.log").read_text()
