"""Material / ChannelData: geometry, cuts, weights, errors, and the two reductions."""

from __future__ import annotations

import numpy as np
import pytest

from sgdstat.data.dataset import (
    HORIZON_EPS,
    ChannelData,
    DatasetError,
    Material,
    bin_solid_angle,
    channel_index,
)
from sgdstat.data.merl_io import INVALID_STORED, MerlFormatError, angles_to_bins, bin_angles
from sgdstat.data.reductions import bin_average, subsample
from sgdstat.geometry import dirs_from_half_diff, half_diff_from_dirs

DIMS = (16, 12, 24)


def _material(dims=DIMS, seed=0, name="toy") -> Material:
    """Positive random values; invalid (-1) where a direction is below the horizon."""
    rng = np.random.default_rng(seed)
    values = rng.lognormal(-2.0, 1.0, size=(3, *dims))
    wi, wo = dirs_from_half_diff(*np.meshgrid(*bin_angles(dims), indexing="ij"))
    below = (wi[..., 2] <= HORIZON_EPS) | (wo[..., 2] <= HORIZON_EPS)
    values[:, below] = INVALID_STORED
    return Material(name, None, dims, values)


def _directions(d: ChannelData):
    return dirs_from_half_diff(d.theta_h, d.theta_d, d.phi_d)


# --------------------------------------------------------------------------- geometry
def test_cosines_hand_computed_bins():
    d = _material().channel(0, grazing_cut_deg=None)
    th, td, pd = bin_angles(DIMS)
    by_index = {(a, b, c): n for n, (a, b, c) in enumerate(zip(d.i, d.j, d.k, strict=True))}
    # theta_h = 0: both directions at theta_d from the normal
    n = by_index[(0, 5, 7)]
    assert d.cos_i[n] == pytest.approx(np.cos(td[5]), abs=1e-15)
    assert d.cos_o[n] == pytest.approx(np.cos(td[5]), abs=1e-15)
    # phi_d = 0 (incidence plane): theta_i = theta_d + theta_h, theta_o = |theta_d - theta_h|
    n = by_index[(8, 3, 0)]
    assert d.cos_i[n] == pytest.approx(np.cos(td[3] + th[8]), abs=1e-15)
    assert d.cos_o[n] == pytest.approx(np.cos(td[3] - th[8]), abs=1e-15)
    # phi_d = pi/2: both at the same angle, cos = cos theta_d cos theta_h
    n = by_index[(8, 3, 12)]
    assert d.cos_i[n] == pytest.approx(np.cos(td[3]) * np.cos(th[8]), abs=1e-15)
    assert d.cos_o[n] == pytest.approx(d.cos_i[n], abs=1e-15)


def test_columns_agree_with_directions_and_grid():
    m = _material()
    d = m.channel(2, grazing_cut_deg=None)
    wi, wo = _directions(d)
    np.testing.assert_allclose(d.cos_i, wi[:, 2], rtol=0, atol=1e-14)
    np.testing.assert_allclose(d.cos_o, wo[:, 2], rtol=0, atol=1e-14)
    # grid indices point at the sample's own table entry and bin
    np.testing.assert_array_equal(d.value, m.values[2][d.i, d.j, d.k])
    th, td, pd = bin_angles(DIMS)
    np.testing.assert_array_equal(d.theta_h, th[d.i])
    np.testing.assert_array_equal(d.theta_d, td[d.j])
    np.testing.assert_array_equal(d.phi_d, pd[d.k])
    # without cuts, exactly the entries above the horizon are kept
    assert len(d) == np.count_nonzero(m.values[2] >= 0)
    np.testing.assert_array_equal(d.count, 1.0)
    np.testing.assert_array_equal(d.weight, 1.0)
    assert d.channel_name == "blue" and d.n_raw == len(d)


def test_horizon_samples_dropped_even_if_stored_valid():
    m = _material()
    values = np.abs(m.values)  # mark nothing invalid
    d = Material("toy", None, DIMS, values).channel(0, grazing_cut_deg=None)
    assert len(d) == np.count_nonzero(m.values[0] >= 0)
    assert d.cos_i.min() > HORIZON_EPS and d.cos_o.min() > HORIZON_EPS


def test_cuts_match_direction_angles():
    m = _material(seed=1)
    full = m.channel(1, grazing_cut_deg=None)
    wi, wo = _directions(full)
    theta_i = np.degrees(np.arccos(wi[:, 2]))
    theta_o = np.degrees(np.arccos(wo[:, 2]))
    tol = 1e-6  # degrees: samples exactly on a cut (up to rounding) are dropped
    d = m.channel(1)  # default: 80 deg
    assert len(d) == np.count_nonzero((theta_i < 80 - tol) & (theta_o < 80 - tol)) < len(full)
    d = m.channel(1, grazing_cut_deg=60, theta_d_cut_deg=45)
    expect = (theta_i < 60 - tol) & (theta_o < 60 - tol) & (np.degrees(full.theta_d) < 45 - tol)
    assert len(d) == np.count_nonzero(expect)
    np.testing.assert_array_equal(d.value, full.value[expect])


def test_nbrdf_valid_counts_before_and_after_cut(nbrdf_merl_dir):
    m = Material.from_file(nbrdf_merl_dir("red-plastic"))
    assert m.name == "red-plastic" and m.dims == (90, 90, 180)
    for c in ("red", "green", "blue"):
        assert len(m.channel(c, grazing_cut_deg=None)) == 1_111_430
    d = m.channel("green")
    assert len(d) < 1_111_430
    assert np.degrees(np.arccos(min(d.cos_i.min(), d.cos_o.min()))) < 80 - 1e-6


# --------------------------------------------------------------------------- weights
def test_solid_angle_weights_total_and_monte_carlo():
    dims = (4, 3, 6)
    omega = bin_solid_angle(dims)
    assert omega.sum() == pytest.approx(8 * np.pi**2, rel=1e-13)
    # independent route: uniform pairs on sphere x sphere (density 1 / (16 pi^2)),
    # binned through direction -> Rusinkiewicz conversion
    rng = np.random.default_rng(7)
    n = 1_000_000
    v = rng.normal(size=(2, n, 3))
    v /= np.linalg.norm(v, axis=-1, keepdims=True)
    th, td, pd, _ = half_diff_from_dirs(v[0], v[1])
    up = th <= np.pi / 2
    i, j, k = angles_to_bins(th[up], td[up], pd[up], dims)
    hist = np.bincount(np.ravel_multi_index((i, j, k), dims), minlength=omega.size)
    p = omega.ravel() / (16 * np.pi**2)
    sd = np.sqrt(n * p * (1 - p))
    assert np.all(np.abs(hist - n * p) < 5 * sd)


def test_solid_angle_weights_in_channel_data():
    m = _material()
    d = m.channel(0, weights="solid_angle", grazing_cut_deg=None)
    np.testing.assert_array_equal(d.weight, bin_solid_angle(DIMS)[d.i, d.j, d.k])
    with pytest.raises(ValueError, match="weights"):
        m.channel(0, weights="cosine")


# --------------------------------------------------------------------------- errors
def _broken(fill_channel_1, name="toy-bad"):
    m = _material()
    values = m.values.copy()
    fill_channel_1(values[1])
    return Material(name, None, DIMS, values)


@pytest.mark.parametrize(
    "fill, kwargs, fault",
    [
        (lambda v: v.fill(-1.0), {}, "no valid sample"),
        (lambda v: v.__setitem__(np.s_[:, :40, :], -1.0), {"theta_d_cut_deg": 10}, "no valid"),
        (lambda v: v.__setitem__(v >= 0, 0.0), {}, "are zero"),
        (lambda v: v.__setitem__((3, 2, 1), np.nan), {}, "non-finite"),
        (lambda v: v.__setitem__((3, 2, 1), np.inf), {}, "non-finite"),
    ],
)
def test_channel_errors_name_material_and_channel(fill, kwargs, fault):
    m = _broken(fill)
    with pytest.raises(DatasetError, match=fault) as info:
        m.channel(1, **kwargs)
    assert "'toy-bad'" in str(info.value) and "channel green" in str(info.value)
    m.channel(0, **kwargs)  # the other channels are fine


def test_bad_file_and_bad_channel():
    with pytest.raises(ValueError, match="channel"):
        channel_index("alpha")
    with pytest.raises(ValueError, match="channel"):
        channel_index(3)
    assert channel_index("blue") == 2 == channel_index(np.int64(2))


def test_from_file_propagates_format_errors(tmp_path):
    path = tmp_path / "junk.binary"
    path.write_bytes(b"\x01\x00\x00\x00" * 3 + b"\x00" * 7)
    with pytest.raises(MerlFormatError, match="junk.binary"):
        Material.from_file(path)


def test_summary_matches_numpy():
    m = _material(seed=3)
    s = m.summary()
    assert s["dims"] == list(DIMS) and s["path"] is None
    for c, color in enumerate(("red", "green", "blue")):
        v = m.values[c][m.values[c] >= 0]
        assert s["channels"][color] == {
            "min": v.min(),
            "max": v.max(),
            "median": np.median(v),
            "n_valid": v.size,
        }


# --------------------------------------------------------------------------- subsample
def test_subsample_keeps_every_theta_h_bin_and_is_seeded():
    d = _material(dims=(30, 20, 40)).channel(0)
    a = subsample(d, 900, seed=11)
    b = subsample(d, 900, seed=11)
    c = subsample(d, 900, seed=12)
    assert len(a) == 900
    assert set(a.i) == set(d.i)
    for name in ("i", "j", "k", "value", "count"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert not np.array_equal(a.value, c.value)
    # honest scaling: raw counts preserved per theta_h bin
    for s in np.unique(d.i):
        assert a.count[a.i == s].sum() == pytest.approx(np.count_nonzero(d.i == s), rel=1e-12)
    assert a.n_raw == pytest.approx(len(d), rel=1e-12)
    # the kept samples are real samples of the input
    flat = np.ravel_multi_index((d.i, d.j, d.k), d.dims)
    pos = np.searchsorted(flat, np.ravel_multi_index((a.i, a.j, a.k), a.dims))
    np.testing.assert_array_equal(d.value[pos], a.value)


def test_subsample_allocation_is_even():
    d = _material(dims=(30, 20, 40)).channel(0)
    sizes = np.bincount(d.i)
    a = subsample(d, 900, seed=0)
    kept = np.bincount(a.i, minlength=sizes.size)
    present = sizes > 0
    # every stratum keeps min(size, q) or q + 1 samples: an even spread
    q = kept[present & (kept < sizes)].min()
    assert np.all((kept[present] == np.minimum(sizes[present], q)) | (kept[present] == q + 1))


def test_subsample_keeps_the_specular_bins_where_uniform_subsampling_loses_them():
    d = _material(dims=(30, 20, 40)).channel(0)
    n_strata = np.unique(d.i).size
    for seed in range(5):
        a = subsample(d, n_strata, seed=seed)
        assert set(a.i) == set(d.i)
    # a uniform random subsample of the same size misses theta_h bins
    rng = np.random.default_rng(0)
    uniform = rng.choice(len(d), size=n_strata, replace=False)
    assert np.unique(d.i[uniform]).size < n_strata


def test_subsample_edge_cases():
    d = _material().channel(0)
    assert subsample(d, len(d) + 5, seed=0) is d
    with pytest.raises(ValueError, match="strata"):
        subsample(d, 3, seed=0)
    # a second subsample keeps the raw scaling of the first
    a = subsample(subsample(d, 400, seed=1), 100, seed=2)
    assert a.n_raw == pytest.approx(len(d), rel=1e-12)


# --------------------------------------------------------------------------- bin average
def test_bin_average_identity_and_counts():
    d = _material().channel(0, weights="solid_angle")
    same = bin_average(d, (1, 1, 1))
    for name in ("theta_h", "theta_d", "phi_d", "value", "weight", "count", "i", "j", "k"):
        np.testing.assert_allclose(getattr(same, name), getattr(d, name), rtol=1e-15, atol=0)
    np.testing.assert_allclose(same.cos_i, d.cos_i, rtol=0, atol=1e-15)
    coarse = bin_average(d, (3, 4, 5))
    assert coarse.dims == (6, 3, 5)
    assert coarse.n_raw == pytest.approx(len(d), rel=1e-12)
    # total weight is kept
    assert np.sum(coarse.count * coarse.weight) == pytest.approx(np.sum(d.weight), rel=1e-12)


def test_bin_average_one_cell_by_hand():
    d = _material(seed=5).channel(1, weights="solid_angle")
    coarse = bin_average(d, (2, 3, 4))
    # coarse cell (3, 1, 2) holds raw i in 6..7, j in 3..5, k in 8..11
    sel = (d.i // 2 == 3) & (d.j // 3 == 1) & (d.k // 4 == 2)
    n = np.flatnonzero((coarse.i == 3) & (coarse.j == 1) & (coarse.k == 2))[0]
    w = d.weight[sel]
    assert coarse.count[n] == np.count_nonzero(sel)
    assert coarse.value[n] == pytest.approx(np.average(d.value[sel], weights=w), rel=1e-13)
    assert coarse.theta_h[n] == pytest.approx(np.average(d.theta_h[sel], weights=w), rel=1e-13)
    assert coarse.weight[n] == pytest.approx(w.mean(), rel=1e-13)
    wi, wo = dirs_from_half_diff(coarse.theta_h[n], coarse.theta_d[n], coarse.phi_d[n])
    assert coarse.cos_i[n] == pytest.approx(wi[2], abs=1e-14)
    assert coarse.cos_o[n] == pytest.approx(wo[2], abs=1e-14)


def test_bin_average_rejects_bad_factors():
    d = _material().channel(0)
    with pytest.raises(ValueError, match="factors"):
        bin_average(d, (0, 1, 1))


def test_lookup_is_nearest_lower_bin():
    m = _material(seed=2)
    th, td, pd = bin_angles(DIMS)
    # just above a bin's lower edge -> that bin; invalid bins -> NaN
    got = m.lookup(th[5] + 1e-9, td[3] + 1e-9, pd[7] + np.pi + 1e-9)  # phi_d folded
    np.testing.assert_array_equal(got, m.values[:, 5, 3, 7])
    assert np.isnan(m.lookup(th[-1], td[-1], 0.0)).all()
    assert m.lookup(np.zeros((2, 4)), 0.1, 0.2).shape == (3, 2, 4)
