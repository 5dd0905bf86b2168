"""The export rules on a real tiny workflow run: the InferenceData works with ArviZ
(``loo``, ``plot_ppc``, ``summary``) and holds what docs/outputs.md says; the command
line writes the same files."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest
import yaml
from scipy import stats
from test_workflow import run  # pytest puts this folder on sys.path

from sgdstat.cli import main
from sgdstat.data.reference import CHANNELS
from sgdstat.export.bbm import parse_bagher_line

MATERIAL = "green-plastic"
CONFIG = {
    "materials": [MATERIAL],
    "synthetic": {"grid": [8, 8, 16]},
    "fit": {"models": ["sgd", "beckmann", "ggx"], "subsample": 0},
    "posterior": {"nwalkers": 16, "max_steps": 1500, "subsample": 300},
    "g1": {"draws": 20},
    "render": {"enabled": False},
    "export": {"draws": 8},
}


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    root = tmp_path_factory.mktemp("export")
    cfg = root / "config.yaml"
    cfg.write_text(yaml.safe_dump(CONFIG))
    targets = [f"results/export/{MATERIAL}/{MATERIAL}{end}"
               for end in (".fit", ".idata.nc", "_beckmann.xml", "_ggx.xml")]
    run(root, *targets, "--configfile", str(cfg))
    return root


def test_inference_data_works_with_arviz(workdir):
    import arviz as az
    import matplotlib

    matplotlib.use("Agg")
    idata = az.from_netcdf(workdir / f"results/export/{MATERIAL}/{MATERIAL}.idata.nc")
    for group in ("posterior", "sample_stats", "observed_data", "log_likelihood",
                  "posterior_predictive", "prior"):
        assert getattr(idata, group, None) is not None, group  # InferenceData or DataTree
    assert list(idata.posterior["alpha"].dims) == ["chain", "draw", "channel"]
    assert list(idata.posterior.channel.values) == list(CHANNELS)
    assert idata.posterior.sizes["draw"] == 8 and idata.posterior.sizes["chain"] == 16
    import json

    n_sub = sum(json.loads((workdir / f"results/posterior/{MATERIAL}/{c}/diagnostics.json")
                           .read_text())["n_sub"] for c in CHANNELS)
    assert idata.log_likelihood["y"].shape == (16, 8, n_sub)  # the sampler's subsamples
    loo = az.loo(idata)
    elpd = loo.elpd if hasattr(loo, "elpd") else loo["elpd_loo"]  # ArviZ 1.x, 0.x
    assert np.isfinite(elpd)
    summary = az.summary(idata)
    assert "alpha[green]" in summary.index and "K[blue]" in summary.index
    if hasattr(az, "plot_ppc_dist"):  # ArviZ 1.x
        assert az.plot_ppc_dist(idata, num_samples=20) is not None
    else:
        assert az.plot_ppc(idata, num_pp_samples=20) is not None


def test_log_likelihood_is_the_gaussian_density_of_each_observation(workdir):
    import arviz as az

    from sgdstat.models.cook_torrance import brdf

    idata = az.from_netcdf(workdir / f"results/export/{MATERIAL}/{MATERIAL}.idata.nc")
    obs = idata.observed_data
    for channel in CHANNELS:
        here = (obs["obs_channel"] == channel).values
        draw = idata.posterior.sel(channel=channel).isel(chain=3, draw=5)
        params = {k: float(draw[k]) for k in ("rho_d", "rho_s", "alpha", "p", "F0", "F1")}
        f = brdf("sgd", params, *(obs[a].values[here] for a in ("theta_h", "theta_d", "phi_d")))
        expected = stats.norm.logpdf(obs["y"].values[here] - np.cbrt(f), scale=float(draw["sigma"]))
        got = idata.log_likelihood["y"].isel(chain=3, draw=5).values[here]
        np.testing.assert_allclose(got, expected, rtol=2e-5, atol=1e-4)  # stored as float32


def test_posterior_draws_are_the_channels_kept_draws(workdir):
    import xarray as xr

    path = workdir / f"results/export/{MATERIAL}/{MATERIAL}.idata.nc"
    merged = xr.open_dataset(path, group="posterior", engine="h5netcdf")
    for channel in CHANNELS:
        own = xr.open_dataset(workdir / f"results/posterior/{MATERIAL}/{channel}/idata.nc",
                              group="posterior", engine="h5netcdf")
        ours = merged["alpha"].sel(channel=channel).values
        np.testing.assert_array_equal(ours[:, 0], own["alpha"].values[:, 0])
        np.testing.assert_array_equal(ours[:, -1], own["alpha"].values[:, -1])


def test_bbm_and_mitsuba_files_and_the_command_line(workdir, tmp_path):
    res = workdir / "results"
    line = (res / f"export/{MATERIAL}/{MATERIAL}.fit").read_text().splitlines()[-1]
    name, values = parse_bagher_line(line)
    assert name == MATERIAL and len(values["K"]) == 3
    for model in ("beckmann", "ggx"):
        root = ET.parse(res / f"export/{MATERIAL}/{MATERIAL}_{model}.xml").getroot()
        assert root.find("bsdf").get("id") == f"{MATERIAL}_{model}"
    args = ["export", "--out", str(tmp_path), "--format", "bbm,mitsuba",
            "--g1", str(res / "g1" / MATERIAL)]
    for model in ("sgd", "beckmann", "ggx"):
        args += ["--fit", str(res / f"fits/{model}/{MATERIAL}.json")]
    assert main(args) == 0
    for end in (".fit", "_beckmann.xml", "_ggx.xml"):
        assert ((tmp_path / f"{MATERIAL}{end}").read_text()
                == (res / f"export/{MATERIAL}/{MATERIAL}{end}").read_text()), end
