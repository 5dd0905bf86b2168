"""Tests of the G1 approximation refit (sgdstat.g1fit) and the ``sgdstat g1fit`` command.

Errors are always recomputed here with the public formulas ``sgdstat.g1_approx`` and
``sgdstat.sgd_G1`` from the stored parameters, never taken from the optimiser.
"""

import json

import numpy as np
import pandas as pd
import pytest

import sgdstat
from sgdstat import g1fit
from sgdstat.cli import main
from sgdstat.data.reference import published_g1, published_sgd
from sgdstat.g1fit import curve, minimax, remez
from sgdstat.g1fit import exact as g1_exact

FAST_ROWS = [int(i) for i in np.linspace(0, 299, 20)]
"""20 rows spread evenly over the table (all three channels occur)."""


def _max_rms(theta, err):
    """Max and continuous RMS of ``err`` over ``theta`` (trapezoid, written out)."""
    sq = err * err
    integral = np.sum(0.5 * (sq[1:] + sq[:-1]) * np.diff(theta))
    return np.abs(err).max(), np.sqrt(integral / (theta[-1] - theta[0]))


def _c_from(lam, k, theta0):
    return np.log1p(1.0 / lam) / (np.pi / 2 - theta0) ** k


@pytest.fixture(scope="module")
def fast_table():
    return g1fit.compare_with_published(rows=FAST_ROWS)


@pytest.fixture(scope="module")
def grid():
    return g1fit.theta_grid()


def test_theta_grid_covers_the_range_and_grazing():
    th = g1fit.theta_grid()
    assert th[0] == 0.0 and th[-1] == np.pi / 2
    assert np.all(np.diff(th) > 0)
    assert np.pi / 2 - th[-2] == pytest.approx(1e-7, rel=1e-8)
    # At least 100 points within 1e-3 rad of grazing, where small-alpha G1 drops.
    assert np.sum(np.pi / 2 - th < 1e-3) >= 100


def test_fast_rows_not_worse_than_published(fast_table):
    stats = g1fit.comparison_stats(fast_table)
    assert stats["n_rows"] == len(FAST_ROWS)
    assert stats["share_not_worse"] >= 0.95
    assert stats["median_ratio"] < 1.0
    assert np.isclose(
        stats["share_not_worse"],
        np.mean(fast_table["max_err"].to_numpy() <= fast_table["published_max_err"].to_numpy()),
    )
    assert "of 20 rows" in g1fit.comparison_summary(fast_table)


@pytest.mark.slow
def test_all_rows_not_worse_than_published():
    table = g1fit.compare_with_published()
    assert len(table) == 300
    assert g1fit.comparison_stats(table)["share_not_worse"] >= 0.95


def test_table_columns_and_order(fast_table):
    assert tuple(fast_table.columns) == g1fit.COMPARISON_COLUMNS
    sgd = published_sgd()
    assert list(fast_table.index) == FAST_ROWS
    assert (fast_table["material"].to_numpy() == sgd["material"].iloc[FAST_ROWS].to_numpy()).all()
    assert (fast_table["channel"].to_numpy() == sgd["channel"].iloc[FAST_ROWS].to_numpy()).all()


def test_table_errors_recomputed_from_stored_parameters(fast_table, grid, tmp_path):
    # Round trip through the CSV, then recompute every error with the public formulas.
    path = tmp_path / "g1_vs_published.csv"
    fast_table.to_csv(path, index=False)
    stored = pd.read_csv(path)
    sgd, pub = published_sgd(), published_g1()
    for pos, (_, row) in zip(FAST_ROWS, stored.iterrows(), strict=True):
        exact = sgdstat.sgd_G1(grid, sgd["alpha"].iloc[pos], sgd["p"].iloc[pos])
        ours = sgdstat.g1_approx(grid, row["lambda"], row["c"], row["k"]) - exact
        theirs = sgdstat.g1_approx(grid, pub["lambda"].iloc[pos], pub["c"].iloc[pos],
                                   pub["k"].iloc[pos]) - exact
        np.testing.assert_allclose(_max_rms(grid, ours), (row["max_err"], row["rms_err"]),
                                   rtol=1e-9, atol=1e-14)
        np.testing.assert_allclose(
            _max_rms(grid, theirs), (row["published_max_err"], row["published_rms_err"]),
            rtol=1e-9, atol=1e-14,
        )
        theta0 = sgdstat.g1_theta0(row["lambda"], row["c"], row["k"])
        assert theta0 == pytest.approx(row["theta0"], abs=1e-9)
        assert np.isfinite(row["c"]) and 1e-300 <= row["c"] <= 1e300


def test_grid_max_error_is_close_to_the_sup(fast_table):
    # An independent grid, 10 times denser, finds at most 1% more error than reported.
    fine = np.unique(np.concatenate([
        np.linspace(0.0, np.pi / 2, 10001), np.pi / 2 - np.geomspace(1e-9, np.pi / 2, 10001)
    ]))
    sgd = published_sgd()
    for pos in FAST_ROWS[::5]:
        row = fast_table.loc[pos]
        exact = sgdstat.sgd_G1(fine, sgd["alpha"].iloc[pos], sgd["p"].iloc[pos])
        err = np.abs(sgdstat.g1_approx(fine, row["lambda"], row["c"], row["k"]) - exact).max()
        assert row["max_err"] <= err <= 1.01 * row["max_err"]


@pytest.mark.parametrize(
    ("lam", "k", "theta0"),
    [(2.5, 12.0, 0.6), (0.5, 40.0, 0.3), (10.0, 6.0, 0.9)],
)
def test_recovers_an_approximation_curve(grid, lam, k, theta0):
    c = _c_from(lam, k, theta0)
    target = sgdstat.g1_approx(grid, lam, c, k)
    fit = g1fit.fit_g1_curve(grid, target)
    refit = sgdstat.g1_approx(grid, fit.lam, fit.c, fit.k)
    assert np.abs(refit - target).max() <= 1e-8
    assert fit.max_err <= 1e-8
    # Moderate k and theta0 inside (0, pi/2): the parameters are identifiable.
    np.testing.assert_allclose([fit.lam, fit.k, fit.theta0], [lam, k, theta0], rtol=1e-6)
    assert fit.log10_c == pytest.approx(np.log10(c), abs=1e-6)
    assert fit.status == "converged"


def test_fit_result_is_consistent(grid):
    fit = g1fit.fit_g1(0.0300126, 0.450056)
    d = fit.to_dict()
    assert list(d) == ["lambda", "c", "log10_c", "k", "theta0", "max_err", "rms_err",
                       "n_starts", "status"]
    assert d["lambda"] == fit.lam
    assert fit.c == pytest.approx(10.0 ** fit.log10_c, rel=1e-12)
    assert sgdstat.g1_theta0(fit.lam, fit.c, fit.k) == pytest.approx(fit.theta0, abs=1e-12)
    assert g1fit.LAMBDA_BOUNDS[0] <= fit.lam <= g1fit.LAMBDA_BOUNDS[1]
    assert g1fit.K_BOUNDS[0] <= fit.k <= g1fit.K_BOUNDS[1]
    assert fit.n_starts > 1
    exact = sgdstat.sgd_G1(grid, 0.0300126, 0.450056)
    err = sgdstat.g1_approx(grid, fit.lam, fit.c, fit.k) - exact
    np.testing.assert_allclose(_max_rms(grid, err), (fit.max_err, fit.rms_err), rtol=1e-9)


def test_minimax_beats_the_l2_fit_in_max_error(grid):
    # From the minimax optimum, a plain least-squares fit of the continuous RMS (trapezoid
    # weights, parameters (ln lambda, ln c, ln k), the public formula) lowers the RMS and
    # raises the maximum error.
    from scipy.optimize import least_squares

    target = sgdstat.sgd_G1(grid, 0.0255721, 0.129135)
    fit = g1fit.fit_g1_curve(grid, target)
    dt = np.diff(grid)
    sqrt_w = np.sqrt(np.concatenate([[0.0], dt]) / 2 + np.concatenate([dt, [0.0]]) / 2)
    sqrt_w /= np.sqrt(grid[-1] - grid[0])

    def curve(x):
        return sgdstat.g1_approx(grid, np.exp(x[0]), k=np.exp(x[2]), log_c=x[1])

    l2 = least_squares(lambda x: sqrt_w * (curve(x) - target),
                       np.log([fit.lam, fit.c, fit.k]), method="lm", xtol=1e-12, ftol=1e-14)
    err = curve(l2.x) - target
    assert np.sqrt(np.sum(l2.fun**2)) == pytest.approx(_max_rms(grid, err)[1], rel=1e-9)
    assert fit.max_err < np.abs(err).max()
    assert fit.rms_err > _max_rms(grid, err)[1]


def test_shape_jacobian_matches_central_differences():
    w = np.pi / 2 - g1fit.theta_grid(65, 64)
    for z in (np.log([2.5, 20.0, 12.0]), np.log([1e-6, 300.0, 500.0]), np.log([1e5, 3.0, 2.0])):
        _, jac = curve._shape(w, z)
        h = 1e-6
        fd = np.stack([
            (curve._shape(w, z + h * e, jac=False) - curve._shape(w, z - h * e, jac=False))
            / (2 * h) for e in np.eye(3)
        ], axis=-1)
        np.testing.assert_allclose(jac, fd, rtol=1e-6, atol=1e-8)


def test_bad_curves_raise(grid):
    y = sgdstat.sgd_G1(grid, 0.03, 0.45)
    with pytest.raises(ValueError, match="same length"):
        g1fit.fit_g1_curve(grid, y[:-1])
    with pytest.raises(ValueError, match="increasing"):
        g1fit.fit_g1_curve(grid[::-1], y[::-1])
    with pytest.raises(ValueError, match="within"):
        g1fit.fit_g1_curve(grid + 0.1, y)
    with pytest.raises(ValueError, match="finite"):
        g1fit.fit_g1_curve(grid, np.where(grid > 1, np.nan, y))
    with pytest.raises(ValueError, match="G1 = 1/2"):
        g1fit.fit_g1_curve(grid, np.ones_like(grid))
    with pytest.raises(ValueError, match="n_polish"):
        g1fit.fit_g1_curve(grid, y, n_polish=0)


@pytest.fixture(scope="module")
def tight_cloud():
    rng = np.random.default_rng(20261212)
    alpha0, p0 = 0.014832, 0.459076  # alum-bronze, red
    alpha = alpha0 * np.exp(0.01 * rng.standard_normal(400))
    p = p0 + 0.005 * rng.standard_normal(400)
    # A coarser grid than the default keeps the test fast.
    return alpha, p, g1fit.propagate(alpha, p, theta=g1fit.theta_grid(257, 256))


def test_propagation_intervals_contain_the_point_fit(tight_cloud):
    alpha, p, res = tight_cloud
    assert len(res.draws) == 400
    np.testing.assert_array_equal(res.draws["alpha"], alpha)
    np.testing.assert_array_equal(res.draws["p"], p)
    s = res.summary
    assert list(s.columns) == ["median", "lower", "upper"]
    assert (s["lower"] <= s["median"]).all() and (s["median"] <= s["upper"]).all()
    ref = res.reference.to_dict()
    for name in ("lambda", "c", "log10_c", "k", "theta0"):
        assert s.loc[name, "lower"] <= ref[name] <= s.loc[name, "upper"], name
    # Quantiles recomputed from the per-draw table.
    np.testing.assert_allclose(s.loc["theta0", ["lower", "upper"]],
                               np.percentile(res.draws["theta0"], [2.5, 97.5]), rtol=1e-12)
    # A tight cloud gives sensible, tight fits: each draw's error close to the point fit's.
    assert (res.draws["max_err"] <= 1.25 * res.reference.max_err).all()
    assert s.loc["theta0", "upper"] - s.loc["theta0", "lower"] < 0.1


def test_propagation_band_tracks_the_exact_band(tight_cloud):
    alpha, p, res = tight_cloud
    assert res.level == 0.95 and res.theta.shape == res.band_lower.shape
    assert np.all(res.band_lower <= res.band_median) and np.all(res.band_median <= res.band_upper)
    # Each fitted curve is within its max error of its exact curve, so each pointwise
    # quantile of the fitted curves is within the largest max error of the exact one.
    exact = sgdstat.sgd_G1(res.theta[None, :], alpha[:, None], p[:, None])
    q = np.quantile(exact, [0.025, 0.5, 0.975], axis=0)
    eps = res.draws["max_err"].max() + 1e-12
    for band, exact_q in zip((res.band_lower, res.band_median, res.band_upper), q, strict=True):
        assert np.abs(band - exact_q).max() <= eps
    ref_curve = sgdstat.g1_approx(res.theta, res.reference.lam, res.reference.c,
                                  res.reference.k)
    assert np.all(res.band_lower - 1e-12 <= ref_curve) and np.all(ref_curve <= res.band_upper
                                                                  + 1e-12)


@pytest.mark.parametrize("spread", ["tight", "p_on_its_bound", "alpha_fixed"])
def test_interpolated_exact_g1_matches_the_quadrature_of_every_draw(spread, monkeypatch):
    """Over a posterior-sized box the interpolation equals the per-draw quadrature to
    1e-12 (it evaluates about 60 exact curves for 400 draws)."""
    rng = np.random.default_rng(7)
    alpha = 0.05 * np.exp(0.03 * rng.standard_normal(400))
    p = 0.6 + 0.02 * rng.standard_normal(400)
    if spread == "p_on_its_bound":
        p = np.abs(0.002 * rng.standard_normal(400))
    elif spread == "alpha_fixed":
        alpha = np.full(400, 0.05)
    theta = g1fit.theta_grid(129, 128)
    calls = []
    original = g1_exact._exact_g1
    monkeypatch.setattr(g1_exact, "_exact_g1", lambda t, a, q: calls.append(np.size(a))
                        or original(t, a, q))
    got = g1fit.exact_g1_draws(theta, alpha, p)
    assert sum(calls) <= 7 * 7 + 8
    exact = sgdstat.sgd_G1(theta[None, :], alpha[:, None], p[:, None])
    np.testing.assert_allclose(got, exact, rtol=0, atol=1e-12)


def test_interpolated_exact_g1_falls_back_to_the_quadrature_over_a_wide_box():
    rng = np.random.default_rng(8)
    alpha = np.exp(rng.uniform(np.log(0.003), np.log(1.0), 200))
    p = rng.uniform(0.0, 2.5, 200)
    theta = g1fit.theta_grid(65, 64)
    exact = sgdstat.sgd_G1(theta[None, :], alpha[:, None], p[:, None])
    np.testing.assert_array_equal(g1fit.exact_g1_draws(theta, alpha, p), exact)


@pytest.mark.parametrize("width", ["tight", "wide"])
def test_batched_fits_are_as_good_as_per_draw_multistart_fits(width):
    """fit_g1_curves (L2 + batched Remez exchange from the median's fits, neighbour
    sweeps) reaches, draw by draw, at least the minimax error of the independent
    per-draw multi-start fit (design + SLSQP polish) of fit_g1_curve."""
    rng = np.random.default_rng(2026)
    scale = {"tight": (0.01, 0.005), "wide": (0.3, 0.08)}[width]
    alpha = 0.02 * np.exp(scale[0] * rng.standard_normal(24))
    p = np.abs(0.5 + scale[1] * rng.standard_normal(24))
    theta = g1fit.theta_grid(257, 256)
    targets = sgdstat.sgd_G1(theta[None, :], alpha[:, None], p[:, None])
    median = g1fit.fit_g1(float(np.median(alpha)), float(np.median(p)), theta=theta)
    x = np.stack([np.log(alpha), p], axis=-1)
    batched = g1fit.fit_g1_curves(theta, targets, starts=[median], coords=x / x.std(axis=0))
    for fit, y in zip(batched, targets, strict=True):
        single = g1fit.fit_g1_curve(theta, y)
        approx = sgdstat.g1_approx(theta, fit.lam, _c_from(fit.lam, fit.k, fit.theta0), fit.k)
        err = np.abs(approx - y).max()
        np.testing.assert_allclose(err, fit.max_err, rtol=1e-9)
        assert err <= single.max_err * (1 + 1e-6) + 1e-12


def test_remez_batch_certifies_equioscillating_minimax_fits(grid):
    """From the three best L2 starts of each curve, some row is certified, and a certified
    row's error equioscillates: four alternating extrema of equal size within the
    certificate's tolerance, and no larger error on the grid (de la Vallee Poussin)."""
    w = np.pi / 2 - grid
    for alpha, p in [(0.01, 0.3), (0.2, 0.9), (0.05, 0.0)]:
        y = sgdstat.sgd_G1(grid, alpha, p)
        starts = minimax._select(minimax._l2_batch(w, y, minimax._design(w, y)), w, y, 3)
        z, ok = remez._remez_batch(w, np.tile(y, (len(starts), 1)), starts)
        assert ok.any()
        for zi in z[ok]:
            lam, b, k = np.exp(zi)
            theta0 = np.pi / 2 - k / b
            r = sgdstat.g1_approx(grid, lam, _c_from(lam, k, theta0), k) - y
            ref, alternates = remez._alternation(r[None, :])
            extrema = r[ref[0]]
            assert alternates[0]
            assert np.all(np.sign(extrema[1:]) == -np.sign(extrema[:-1]))
            assert np.abs(r).max() <= (1 + 1e-6) * np.abs(extrema).min()


def test_propagation_rejects_bad_draws():
    with pytest.raises(ValueError, match="same length"):
        g1fit.propagate([0.01, 0.02], [0.4])
    with pytest.raises(ValueError, match="level"):
        g1fit.propagate([0.01, 0.02], [0.4, 0.5], level=1.5)
    with pytest.raises(ValueError, match="alpha > 0"):
        g1fit.propagate([0.01, -0.02], [0.4, 0.5])
    with pytest.raises(ValueError, match="p >= 0"):
        g1fit.fit_g1(0.01, -0.1)


def test_cli_json_matches_library(capsys):
    assert main(["g1fit", "--alpha", "0.0300126", "--p", "0.450056", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    fit = g1fit.fit_g1(0.0300126, 0.450056)
    assert out["alpha"] == 0.0300126 and out["p"] == 0.450056
    for key, value in fit.to_dict().items():
        assert out[key] == value


def test_cli_text_and_errors(capsys):
    assert main(["g1fit", "--alpha", "0.0300126", "--p", "0.450056"]) == 0
    text = capsys.readouterr().out
    for name in ("lambda", "c ", "k ", "theta0", "max_err", "rms_err"):
        assert name in text
    assert main(["g1fit", "--alpha", "0", "--p", "0.4"]) == 1
    assert "--alpha must be" in capsys.readouterr().err
    assert main(["g1fit", "--alpha", "0.01", "--p", "nan"]) == 1
    assert "--p must be" in capsys.readouterr().err


def test_g1_refit_result():
    rng = np.random.default_rng(2)
    alpha = 0.002 * np.exp(0.05 * rng.standard_normal(5))
    p = 0.75 + 0.02 * rng.standard_normal(5)
    theta = g1fit.theta_grid(129, 128)
    band = g1fit.g1_band_theta(31, 30)
    out = g1fit.g1_posterior_refit(alpha, p, alpha_ml=0.0021, p_ml=0.74, material="m",
                                   channel="red", theta=theta, band_theta=band)
    assert out["n_draws"] == 5 and out["material"] == "m" and out["channel"] == "red"
    pt = out["point"]
    approx = sgdstat.g1_approx(theta, pt["lambda"], k=pt["k"],
                               log_c=pt["log10_c"] * np.log(10.0))
    exact_ml = sgdstat.sgd_G1(theta, 0.0021, 0.74)
    assert pt["max_err"] == pytest.approx(np.abs(approx - exact_ml).max(), rel=1e-9)
    for q, iv in out["intervals"].items():
        lo, med, hi = np.quantile(out["draws"][q], [0.025, 0.5, 0.975])
        assert (iv["lower"], iv["median"], iv["upper"]) == pytest.approx((lo, med, hi))
    np.testing.assert_allclose(out["draws"]["c"], 10.0 ** np.asarray(out["draws"]["log10_c"]),
                               rtol=1e-9)
    b = {k: np.asarray(v) for k, v in out["band"].items()}
    np.testing.assert_array_equal(b["theta"], band)
    assert np.all(b["lower"] <= b["median"]) and np.all(b["median"] <= b["upper"])
    np.testing.assert_allclose(b["exact_ml"], sgdstat.sgd_G1(band, 0.0021, 0.74), rtol=1e-12)
    exact = sgdstat.sgd_G1(band[None, :], alpha[:, None], p[:, None])
    np.testing.assert_allclose(b["exact_lower"], np.quantile(exact, 0.025, axis=0))
    with pytest.raises(ValueError, match="'m', channel red: need at least 2"):
        g1fit.g1_posterior_refit(alpha[:1], p[:1], alpha_ml=0.002, p_ml=0.7, material="m",
                           channel="red", theta=theta)


def test_package_exports_are_the_objects_not_submodules():
    # Importing a submodule binds its name on the package: an export named like a
    # submodule would then resolve to the module once that module has been imported.
    import importlib
    import pkgutil
    import types

    for info in pkgutil.iter_modules(g1fit.__path__):
        importlib.import_module(f"sgdstat.g1fit.{info.name}")
    for name in g1fit.__all__:
        assert not isinstance(getattr(g1fit, name), types.ModuleType), name
