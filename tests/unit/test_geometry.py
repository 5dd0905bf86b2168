"""Tests of the Rusinkiewicz parametrisation (sgdstat.geometry)."""

import casadi as ca
import numpy as np
import pytest

from sgdstat.backend import CASADI
from sgdstat.geometry import (
    cos_theta_io,
    dirs_from_half_diff,
    half_diff_from_dirs,
    spherical_to_dir,
)


def _random_upper(rng, n):
    v = rng.normal(size=(n, 3))
    v[:, 2] = np.abs(v[:, 2])
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def test_round_trip_directions():
    rng = np.random.default_rng(12)
    wi, wo = _random_upper(rng, 10_000), _random_upper(rng, 10_000)
    th, td, pd, ph = half_diff_from_dirs(wi, wo)
    wi2, wo2 = dirs_from_half_diff(th, td, pd, ph)
    np.testing.assert_allclose(wi2, wi, rtol=0, atol=1e-12)
    np.testing.assert_allclose(wo2, wo, rtol=0, atol=1e-12)


def test_round_trip_angles():
    rng = np.random.default_rng(3)
    n = 10_000
    th = rng.uniform(0, np.pi / 2, n)
    td = rng.uniform(0, np.pi / 2, n)
    pd = rng.uniform(-np.pi, np.pi, n)
    ph = rng.uniform(-np.pi, np.pi, n)
    th2, td2, pd2, ph2 = half_diff_from_dirs(*dirs_from_half_diff(th, td, pd, ph))
    np.testing.assert_allclose(th2, th, atol=1e-12)
    np.testing.assert_allclose(td2, td, atol=1e-12)
    np.testing.assert_allclose(np.angle(np.exp(1j * (pd2 - pd))), 0, atol=1e-11)
    np.testing.assert_allclose(np.angle(np.exp(1j * (ph2 - ph))), 0, atol=1e-11)


def test_half_vector_and_difference_angle_definitions():
    rng = np.random.default_rng(5)
    wi, wo = _random_upper(rng, 1000), _random_upper(rng, 1000)
    th, td, pd, ph = half_diff_from_dirs(wi, wo)
    h = (wi + wo) / np.linalg.norm(wi + wo, axis=1, keepdims=True)
    np.testing.assert_allclose(np.cos(th), h[:, 2], atol=1e-13)
    np.testing.assert_allclose(np.cos(td), np.sum(wi * h, axis=1), atol=1e-13)
    np.testing.assert_allclose(spherical_to_dir(th, ph), h, atol=1e-13)


def test_cos_io_closed_form_matches_directions():
    rng = np.random.default_rng(7)
    n = 10_000
    th, td = rng.uniform(0, np.pi / 2, (2, n))
    pd = rng.uniform(0, np.pi, n)
    wi, wo = dirs_from_half_diff(th, td, pd, rng.uniform(-np.pi, np.pi, n))
    ci, co = cos_theta_io(th, td, pd)
    np.testing.assert_allclose(ci, wi[:, 2], atol=1e-13)
    np.testing.assert_allclose(co, wo[:, 2], atol=1e-13)


def test_cos_io_casadi_matches_numpy():
    th, td, pd = (ca.SX.sym(s) for s in "abc")
    f = ca.Function("cio", [th, td, pd], list(cos_theta_io(th, td, pd, xp=CASADI)))
    rng = np.random.default_rng(1)
    a = rng.uniform(0, np.pi / 2, (3, 100))
    ci, co = f(a[0][None], a[1][None], a[2][None])
    ref_i, ref_o = cos_theta_io(*a)
    np.testing.assert_allclose(np.asarray(ci).ravel(), ref_i, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(np.asarray(co).ravel(), ref_o, rtol=1e-14, atol=1e-15)


def test_specular_configuration():
    # theta_h = 0: mirror pair, theta_i = theta_o = theta_d
    wi, wo = dirs_from_half_diff(0.0, 0.4, 1.1)
    assert wi[2] == pytest.approx(np.cos(0.4), abs=1e-15)
    np.testing.assert_allclose(wo, [-wi[0], -wi[1], wi[2]], atol=1e-15)


def test_half_diff_above_masks_pairs_below_the_horizon():
    from sgdstat.geometry import half_diff_above, half_diff_from_dirs, spherical_to_dir

    rng = np.random.default_rng(7)
    wi = spherical_to_dir(rng.uniform(0, np.pi, 500), rng.uniform(0, 2 * np.pi, 500))
    wo = spherical_to_dir(rng.uniform(0, np.pi, 500), rng.uniform(0, 2 * np.pi, 500))
    above, th, td, pd = half_diff_above(wi, wo)
    np.testing.assert_array_equal(above, (wi[:, 2] > 0) & (wo[:, 2] > 0))
    ref = half_diff_from_dirs(wi[above], wo[above])
    for got, want in zip((th, td, pd), ref[:3], strict=True):
        np.testing.assert_array_equal(got[above], want)
    assert np.all(th[~above] == 0.0) and np.all(td[~above] == 0.0)
