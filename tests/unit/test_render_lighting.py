"""Tests of sgdstat.render.lighting: sky radiance, sun sampling, analytic irradiance."""

import numpy as np
import pytest

from sgdstat.render.lighting import PointLight, SkyEnvironment, make_lighting, normalize


def _hemisphere_quadrature(n, n_theta=400, n_phi=800):
    """Midpoint-rule directions and weights (sr) of the hemisphere around unit normal ``n``."""
    theta = (np.arange(n_theta) + 0.5) * (np.pi / 2 / n_theta)
    phi = (np.arange(n_phi) + 0.5) * (2 * np.pi / n_phi)
    th, ph = np.meshgrid(theta, phi, indexing="ij")
    local = np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], -1)
    a = np.array([1.0, 0, 0]) if abs(n[0]) < 0.9 else np.array([0, 1.0, 0])
    t = normalize(np.cross(n, a))
    b = np.cross(n, t)
    w = local @ np.stack([t, b, n])
    dw = np.sin(th) * (np.pi / 2 / n_theta) * (2 * np.pi / n_phi)
    return w, dw, np.cos(th)


def _cap_quadrature(s, delta, n_t=64, n_phi=64):
    """Gauss-Legendre directions and weights (sr) over the cap of half-angle ``delta`` at ``s``."""
    x, wx = np.polynomial.legendre.leggauss(n_t)
    t = 0.5 * delta * (x + 1)
    wt = 0.5 * delta * wx
    phi = (np.arange(n_phi) + 0.5) * (2 * np.pi / n_phi)
    tt, pp = np.meshgrid(t, phi, indexing="ij")
    a = np.array([1.0, 0, 0]) if abs(s[0]) < 0.9 else np.array([0, 1.0, 0])
    e1 = normalize(np.cross(s, a))
    e2 = np.cross(s, e1)
    w = (
        (np.sin(tt) * np.cos(pp))[..., None] * e1
        + (np.sin(tt) * np.sin(pp))[..., None] * e2
        + np.cos(tt)[..., None] * s
    )
    dw = (wt[:, None] * np.sin(tt)) * (2 * np.pi / n_phi)
    return w, dw


def test_sky_gradient_end_points():
    env = SkyEnvironment()
    np.testing.assert_allclose(env.sky_radiance(np.array([0.0, 1.0, 0.0])), env.zenith, rtol=1e-14)
    np.testing.assert_allclose(env.sky_radiance(np.array([0.0, -1.0, 0.0])), env.ground, rtol=1e-14)
    horizon = 0.5 * (np.array(env.zenith) + np.array(env.ground))
    np.testing.assert_allclose(env.sky_radiance(np.array([1.0, 0.0, 0.0])), horizon, rtol=1e-14)


def test_sun_radiance_gives_the_stated_irradiance():
    env = SkyEnvironment()
    s = normalize(env.sun_direction)
    w, dw = _cap_quadrature(s, env.sun_radius)
    e = np.einsum("ij,ij,k->k", dw, w @ s, env.sun_radiance)
    np.testing.assert_allclose(e, env.sun_irradiance, rtol=1e-10)
    assert np.sum(dw) == pytest.approx(env.sun_solid_angle, rel=1e-12)


def test_sun_samples_are_uniform_on_the_disc():
    env = SkyEnvironment(sun_radius=0.3)
    rng = np.random.default_rng(0)
    n = 200_000
    w, pdf = env.sample_sun(rng.random(n), rng.random(n))
    s = normalize(env.sun_direction)
    np.testing.assert_allclose(np.linalg.norm(w, axis=-1), 1.0, rtol=0, atol=1e-12)
    c = w @ s
    lo = np.cos(0.3)
    assert np.all(c >= lo - 1e-12)
    assert pdf == pytest.approx(1 / env.sun_solid_angle)
    # cos(angle to s) is uniform on [cos delta, 1] for a uniform cap
    assert np.mean(c) == pytest.approx(0.5 * (1 + lo), abs=4 * (1 - lo) / np.sqrt(12 * n))
    # the azimuth about s is uniform: mean of the perpendicular part vanishes
    perp = w - c[:, None] * s
    assert np.all(np.abs(perp.mean(axis=0)) < 4 * np.sin(0.3) / np.sqrt(n))
    np.testing.assert_allclose(env.sun_pdf(w[:10]), 1 / env.sun_solid_angle)
    assert env.sun_pdf(-s) == 0.0


@pytest.mark.parametrize(
    "normal",
    [(0.0, 0.0, 1.0), (0.3, 0.5, 0.81), (-0.6, 0.1, 0.79), (0.2, -0.9, 0.39), (0.9, 0.1, -0.42)],
)
def test_analytic_irradiance_matches_quadrature(normal):
    env = SkyEnvironment()
    n = normalize(np.array(normal))
    w, dw, cos = _hemisphere_quadrature(n)
    e_sky = np.einsum("ij,ijk->k", dw * cos, env.sky_radiance(w))
    s = normalize(env.sun_direction)
    wc, dwc = _cap_quadrature(s, env.sun_radius)
    e_sun = np.einsum("ij,k->k", dwc * np.maximum(wc @ n, 0.0), env.sun_radiance)
    e = env.irradiance(n)
    assert np.all(np.isfinite(e))
    np.testing.assert_allclose(e, e_sky + e_sun, rtol=2e-5)


def test_irradiance_is_nan_where_the_sun_straddles_the_horizon():
    env = SkyEnvironment()
    s = normalize(env.sun_direction)
    a = normalize(np.cross(s, [0.0, 0.0, 1.0]))
    n = normalize(a + 0.5 * np.sin(env.sun_radius) * s)  # n . s ~ 0.5 sin(delta)
    assert np.all(np.isnan(env.irradiance(n)))


def test_lighting_validation_and_factory():
    with pytest.raises(ValueError):
        SkyEnvironment(zenith=(1.0, -1.0, 0.0))
    with pytest.raises(ValueError):
        SkyEnvironment(sun_radius=0.0)
    with pytest.raises(ValueError):
        PointLight(irradiance=(1.0, 2.0))
    with pytest.raises(ValueError):
        make_lighting("studio")
    assert isinstance(make_lighting("sky"), SkyEnvironment)
    light = make_lighting("point")
    assert isinstance(light, PointLight)
    assert np.linalg.norm(light.unit_direction) == pytest.approx(1.0)
