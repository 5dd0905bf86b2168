"""Tests of sgdstat.render.compare: Delta E maps and statistics, files, the comparison pipeline."""

import csv
import json

import numpy as np
import pytest
from matplotlib import image as mpimg

from sgdstat.data.merl_io import bin_angles
from sgdstat.models.cook_torrance import brdf
from sgdstat.render.compare import (
    DATA_LABEL,
    STATS_COLUMNS,
    compare_renders,
    delta_e_map,
    delta_e_stats,
    load_fit,
    load_posterior_mean,
    render_comparison,
    save_heatmap,
    write_comparison,
    write_stats_csv,
)
from sgdstat.render.lighting import PointLight

GGX = [dict(rho_d=0.1 + 0.05 * c, rho_s=0.3, alpha=0.2, F0=0.05, F1=0.0) for c in range(3)]


def _tabulate(model, params, dims=(24, 24, 48)):
    """A MERL-format table of an analytic BRDF at the bin angles."""
    th, td, pd = np.meshgrid(*bin_angles(dims), indexing="ij")
    return np.stack([brdf(model, p, th, td, pd) for p in params])


def test_delta_e_map_of_an_image_with_itself_is_zero():
    rng = np.random.default_rng(0)
    img = rng.random((10, 12, 3))
    mask = rng.random((10, 12)) > 0.3
    de = delta_e_map(img, img, mask)
    assert np.all(de[mask] == 0.0)
    assert np.all(np.isnan(de[~mask]))
    with pytest.raises(ValueError):
        delta_e_map(img, img[:5])


def test_delta_e_stats_mean_and_percentile():
    de = np.full((11, 11), np.nan)
    de.flat[:101] = np.arange(101.0)  # 0..100: mean 50, 95th percentile 95
    row = delta_e_stats(de, model="m")
    assert row == {"model": "m", "mean_delta_e": 50.0, "p95_delta_e": 95.0, "n_pixels": 101}
    with pytest.raises(ValueError):
        delta_e_stats(np.full(3, np.nan))


def test_compare_renders_uses_one_exposure_and_the_reference():
    rng = np.random.default_rng(1)
    ref = rng.random((8, 8, 3))
    renders = {"data": ref, "same": ref.copy(), "brighter": 2 * ref}
    mask = np.ones((8, 8), bool)
    display, maps, rows, exposure = compare_renders(renders, "data", mask)
    assert set(maps) == {"same", "brighter"}
    assert rows[0]["model"] == "same" and rows[0]["mean_delta_e"] == 0.0
    assert rows[1]["mean_delta_e"] > 1.0
    _, _, _, e2 = compare_renders({"data": ref, "x": 5 * ref}, "data", mask)
    assert e2 == pytest.approx(exposure)  # the exposure comes from the reference only
    with pytest.raises(KeyError):
        compare_renders(renders, "missing", mask)


def test_heatmap_and_csv_files(tmp_path):
    de = np.linspace(0, 5, 64).reshape(8, 8)
    de[0, 0] = np.nan
    save_heatmap(de, tmp_path / "h.png", title="t")
    img = mpimg.imread(tmp_path / "h.png")
    assert img.ndim == 3 and img.shape[1] > img.shape[0]  # the colour bar widens the figure
    write_stats_csv([delta_e_stats(de, "ggx")], tmp_path / "s.csv", material="mat")
    with open(tmp_path / "s.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == ["material", *STATS_COLUMNS]
    assert rows[0]["material"] == "mat" and float(rows[0]["p95_delta_e"]) > 0


def test_load_fit_and_posterior_mean(tmp_path):
    fit = {
        "model": "ggx",
        "channels": {
            c: {"params": dict(p, extra=1.0)}
            for c, p in zip(("red", "green", "blue"), GGX, strict=True)
        },
    }
    (tmp_path / "f.json").write_text(json.dumps(fit))
    model, params = load_fit(tmp_path / "f.json")
    assert model == "ggx" and params == GGX
    paths = []
    for c, p in enumerate(GGX):
        path = tmp_path / f"summary_{c}.csv"
        lines = (
            ["parameter,median,mean,sd"]
            + [f"{k},0,{v},0" for k, v in p.items()]
            + ["sigma,0,0.1,0"]
        )
        path.write_text("\n".join(lines) + "\n")
        paths.append(path)
    assert load_posterior_mean(paths, "ggx") == GGX
    with pytest.raises(ValueError):
        load_posterior_mean(paths[:2], "ggx")


def test_point_light_comparison_of_a_tabulated_model_is_close_to_zero(tmp_path):
    # the data are the GGX model itself on a MERL grid: only interpolation separates them
    table = _tabulate("ggx", GGX)
    wrong = [dict(p, alpha=0.5) for p in GGX]
    comp = render_comparison(
        table,
        {"ggx": ("ggx", GGX), "wrong": ("ggx", wrong)},
        lighting=PointLight(),
        resolution=48,
        spp=4,
    )
    stats = {r["model"]: r for r in comp.rows}
    assert stats["ggx"]["mean_delta_e"] < 0.5
    assert stats["wrong"]["mean_delta_e"] > 3 * stats["ggx"]["mean_delta_e"]
    paths = write_comparison(comp, tmp_path / "img", tmp_path / "stats.csv", material="synthetic")
    names = {p.name for p in paths}
    assert {
        f"{DATA_LABEL}.png",
        "ggx.png",
        "wrong.png",
        "ggx_delta_e.png",
        "wrong_delta_e.png",
        "stats.csv",
    } <= names
    assert mpimg.imread(tmp_path / "img" / "ggx.png").shape[:2] == (48, 48)


def test_sky_comparison_of_a_model_with_its_table_shares_the_samples():
    """The data and the fit are estimated from the same directions, so only the table's
    interpolation separates them: mean Delta E about 0.05 at 32 spp (with a proposal per
    render, as before the shared samples, Monte Carlo noise gave about 0.42)."""
    table = _tabulate("ggx", GGX)
    for seed in (3, 4):
        comp = render_comparison(table, {"ggx": ("ggx", GGX)}, resolution=24, spp=32, seed=seed)
        assert comp.renders[DATA_LABEL].shape == (24, 24, 3)
        assert comp.rows[0]["mean_delta_e"] < 0.15


def test_render_comparison_argument_errors():
    table = _tabulate("ggx", GGX, dims=(4, 4, 8))
    with pytest.raises(ValueError):
        render_comparison(table, {})
    with pytest.raises(ValueError):
        render_comparison(table, {DATA_LABEL: ("ggx", GGX)})
