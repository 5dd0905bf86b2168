"""Unit tests of sgdstat.posterior.summary."""

import numpy as np
import pytest

from sgdstat.fit.transforms import parameter_space
from sgdstat.models.sgd import sgd_K
from sgdstat.posterior.summary import (
    TABLE_COLUMNS,
    add_derived,
    natural_draws,
    posterior_table,
    read_posterior,
    select_draws,
    to_inference_data,
)


def test_table_matches_numpy_quantiles_and_hdi_of_a_normal():
    x = np.random.default_rng(0).normal(2.0, 0.5, size=(8, 5000))
    t = posterior_table({"a": x})
    assert list(t.columns) == list(TABLE_COLUMNS)
    row = t.loc["a"]
    flat = x.ravel()
    assert row["median"] == np.percentile(flat, 50)
    assert row["eti68_low"] == pytest.approx(np.percentile(flat, 16), rel=1e-12)
    assert row["eti95_high"] == pytest.approx(np.percentile(flat, 97.5), rel=1e-12)
    assert row["sd"] == pytest.approx(flat.std(ddof=1), rel=1e-12)
    # symmetric unimodal: HDI ~ equal-tailed interval (MC error ~ 0.01 at 40000 draws)
    assert row["hdi95_low"] == pytest.approx(row["eti95_low"], abs=0.02)
    assert row["hdi95_high"] == pytest.approx(row["eti95_high"], abs=0.02)


def test_hdi_is_shorter_than_eti_for_a_skewed_posterior():
    x = np.random.default_rng(1).exponential(1.0, 40000)
    row = posterior_table({"s": x}).loc["s"]
    assert row["hdi95_high"] - row["hdi95_low"] < row["eti95_high"] - row["eti95_low"]
    assert row["hdi95_low"] == pytest.approx(0.0, abs=0.01)


def test_derived_k_for_sgd_only():
    draws = {"alpha": np.array([[0.1, 0.3]]), "p": np.array([[0.5, 1.1]])}
    out = add_derived(draws, "sgd")
    np.testing.assert_allclose(out["K"], sgd_K(draws["alpha"], draws["p"]), rtol=1e-14)
    assert "K" not in add_derived({"alpha": np.ones((1, 2))}, "ggx")


def test_natural_draws_layout():
    space = parameter_space("ggx", "gaussian_cbrt")
    kept = np.random.default_rng(2).normal(size=(7, 4, space.ndim))  # (draws, walkers, d)
    nat = natural_draws(space, kept)
    assert set(nat) == set(space.names)
    assert nat["alpha"].shape == (4, 7)
    np.testing.assert_allclose(nat["rho_d"][1, 3], space.to_natural(kept[3, 1])["rho_d"])


def test_inference_data_roundtrip(tmp_path):
    import arviz as az

    draws = {"a": np.random.default_rng(3).normal(size=(4, 50))}
    idata = to_inference_data(draws, log_prob=np.zeros((4, 50)), attrs={"note": "x"})
    path = tmp_path / "post.nc"
    idata.to_netcdf(path)
    back = az.from_netcdf(path)
    np.testing.assert_array_equal(back.posterior["a"].values, draws["a"])
    assert back.posterior.attrs["note"] == "x" and "lp" in back.sample_stats


def test_read_posterior_equals_arviz_posterior_group(tmp_path):
    import arviz as az
    import xarray as xr

    rng = np.random.default_rng(4)
    draws = {"a": rng.normal(size=(4, 50)), "b": rng.gamma(2.0, size=(4, 50))}
    path = tmp_path / "post.nc"
    to_inference_data(draws, log_prob=np.zeros((4, 50)), attrs={"note": "x"}).to_netcdf(path)
    ours = read_posterior(path)
    theirs = az.from_netcdf(path)["posterior"]  # ArviZ 0.x: a Dataset; 1.x: a DataTree node
    if isinstance(theirs, xr.DataTree):
        theirs = theirs.to_dataset()
    xr.testing.assert_identical(ours, theirs)
    assert "lp" not in ours  # sample_stats stays in its own group
    path.unlink()  # loaded into memory: the file is not needed any more
    np.testing.assert_array_equal(ours["b"].values, draws["b"])


def test_select_draws_is_seeded_and_keeps_order():
    post = {"alpha": np.arange(40.0).reshape(4, 10), "p": -np.arange(40.0).reshape(4, 10)}
    a = select_draws(post, ("alpha", "p"), 7, seed=5)
    b = select_draws(post, ("alpha", "p"), 7, seed=5)
    np.testing.assert_array_equal(a["alpha"], b["alpha"])
    assert len(np.unique(a["alpha"])) == 7 and np.all(np.diff(a["alpha"]) > 0)
    np.testing.assert_array_equal(a["p"], -a["alpha"])  # same draws for every variable
    assert not np.array_equal(a["alpha"], select_draws(post, ("alpha",), 7, seed=6)["alpha"])
    np.testing.assert_array_equal(select_draws(post, ("alpha",), 100, seed=0)["alpha"],
                                  np.arange(40.0))
