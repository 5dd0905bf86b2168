"""Tests of sgdstat.render.merl_lookup: trilinear MERL interpolation and invalid bins."""

import numpy as np
import pytest

from sgdstat.data.merl_io import angles_to_bins, bin_angles, read_merl, write_merl
from sgdstat.geometry import dirs_from_half_diff
from sgdstat.render.merl_lookup import MerlTable, bin_coordinates

DIMS = (6, 5, 8)


def _random_table(seed=0, dims=DIMS):
    return np.random.default_rng(seed).random((3,) + dims) + 0.1


def _random_angles(n, seed=1):
    rng = np.random.default_rng(seed)
    return rng.uniform(0, np.pi / 2, n), rng.uniform(0, np.pi / 2, n), rng.uniform(-np.pi, np.pi, n)


def test_lookup_at_bin_angles_returns_stored_values():
    v = _random_table()
    th, td, pd = bin_angles(DIMS)
    i, j, k = np.meshgrid(np.arange(DIMS[0]), np.arange(DIMS[1]), np.arange(DIMS[2]), indexing="ij")
    f, ok = MerlTable(v).lookup(th[i], td[j], pd[k])
    assert ok.all()
    np.testing.assert_allclose(f, np.moveaxis(v, 0, -1), rtol=1e-12, atol=0)


def test_reproduces_tables_linear_in_bin_coordinates():
    # v = a + b i + c j (constant in k): trilinear interpolation is exact for it
    i, j = np.meshgrid(np.arange(DIMS[0]), np.arange(DIMS[1]), indexing="ij")
    coef = np.array([[0.5, 0.2, 0.1], [1.0, 0.05, 0.3], [0.2, 0.4, 0.01]])
    v = np.stack([np.broadcast_to((a + b * i + c * j)[..., None], DIMS) for a, b, c in coef])
    th, td, pd = _random_angles(500)
    xh = np.minimum(np.sqrt(th / (np.pi / 2)) * DIMS[0], DIMS[0] - 1)  # MERL theta_h index map
    xd = np.minimum(td / (np.pi / 2) * DIMS[1], DIMS[1] - 1)
    f, _ = MerlTable(v).lookup(th, td, pd)
    expected = coef[:, 0] + coef[:, 1] * xh[:, None] + coef[:, 2] * xd[:, None]
    np.testing.assert_allclose(f, expected, rtol=1e-12)


def test_phi_d_is_periodic_and_folded_by_reciprocity():
    v = _random_table(2)
    table = MerlTable(v)
    th, td, pd = _random_angles(200, seed=3)
    np.testing.assert_allclose(
        table.lookup(th, td, pd)[0], table.lookup(th, td, pd + np.pi)[0], rtol=1e-12
    )
    # between the last bin and pi (== bin 0) the lookup blends bin n-1 and bin 0
    n = DIMS[2]
    frac = 0.3
    f, _ = table.lookup(0.0, 0.0, (n - 1 + frac) * np.pi / n)
    np.testing.assert_allclose(f, (1 - frac) * v[:, 0, 0, n - 1] + frac * v[:, 0, 0, 0], rtol=1e-12)


def test_floor_of_bin_coordinates_is_the_merl_index():
    th, td, pd = _random_angles(2000, seed=4)
    xh, xd, xp = bin_coordinates(th, td, pd, DIMS)
    i, j, k = angles_to_bins(th, td, pd, DIMS)
    np.testing.assert_array_equal(np.floor(xh), i)
    np.testing.assert_array_equal(np.floor(xd), j)
    np.testing.assert_array_equal(np.floor(xp), k)


def test_invalid_bins_are_skipped_and_weights_renormalised():
    v = _random_table(5)
    v[0, 2, 1, 3] = -1.0  # invalid red bin
    table = MerlTable(v)
    th, td, pd = bin_angles(DIMS)
    # half-way between theta_d bins 1 and 2 at (i=2, k=3): only the j=2 neighbour is valid
    f, ok = table.lookup(th[2], 0.5 * (td[1] + td[2]), pd[3])
    assert ok.all()
    assert f[0] == pytest.approx(v[0, 2, 2, 3], rel=1e-12)
    assert f[1] == pytest.approx(0.5 * (v[1, 2, 1, 3] + v[1, 2, 2, 3]), rel=1e-12)


def test_cells_with_no_valid_bin_give_zero_and_a_flag():
    v = _random_table(6)
    v[2, 3:5, 2:4, 5:7] = -1.0  # a whole blue cell
    th, td, pd = bin_angles(DIMS)
    x = 0.5  # the middle of the cell in bin coordinates
    f, ok = MerlTable(v).lookup(
        ((3 + x) / DIMS[0]) ** 2 * np.pi / 2,
        (2 + x) * np.pi / (2 * DIMS[1]),
        (5 + x) * np.pi / DIMS[2],
    )
    assert f[2] == 0.0 and not ok[2]
    assert ok[0] and ok[1] and f[0] > 0


def test_direction_api_matches_angle_api_and_masks_the_horizon():
    v = _random_table(7)
    table = MerlTable(v)
    th, td, pd = _random_angles(300, seed=8)
    wi, wo = dirs_from_half_diff(th, td, pd, phi_h=1.3)
    above = (wi[:, 2] > 0) & (wo[:, 2] > 0)
    assert 50 < above.sum() < 300
    f = table(wi, wo)
    np.testing.assert_allclose(f[above], table.lookup(th, td, pd)[0][above], rtol=1e-10)
    assert np.all(f[~above] == 0.0)
    below = np.concatenate([wi[:, :2], -np.abs(wi[:, 2:])], axis=1)
    assert np.all(table(below, wo) == 0.0)


def test_rejects_bad_shapes_and_non_finite_values():
    with pytest.raises(ValueError):
        MerlTable(np.ones((2, 3, 3, 3)))
    v = np.ones((3, 2, 2, 2))
    v[0, 0, 0, 0] = np.nan
    with pytest.raises(ValueError):
        MerlTable(v)


def test_reads_a_written_merl_file(tmp_path):
    v = _random_table(9)
    v[1, 0, 4, :] = -1.0
    write_merl(tmp_path / "m.binary", v)
    table = MerlTable(read_merl(tmp_path / "m.binary"))
    th, td, pd = bin_angles(DIMS)
    f, ok = table.lookup(th[3], td[2], pd[1])
    np.testing.assert_allclose(f, v[:, 3, 2, 1], rtol=1e-12)


def test_nbrdf_standin_lookup_on_reduced_grid(nbrdf_merl_dir):
    dims = (16, 16, 32)
    values = read_merl(nbrdf_merl_dir("red-plastic", dims))
    table = MerlTable(values)
    th, td, pd = bin_angles(dims)
    f, ok = table.lookup(th[5], td[4], pd[7])
    np.testing.assert_allclose(f[ok], values[:, 5, 4, 7][ok], rtol=1e-12)
    assert np.all(f >= 0)
