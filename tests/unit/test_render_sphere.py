"""Tests of the sphere renders: the view and estimators (sgdstat.render.sphere), the seed
proposal (sgdstat.render.proposal) and the analytic material (sgdstat.render.analytic)."""

import numpy as np
import pytest

from sgdstat.models.cook_torrance import brdf
from sgdstat.models.sampling import directional_albedo
from sgdstat.render.analytic import AnalyticBRDF, analytic_material
from sgdstat.render.lighting import PointLight, SkyEnvironment, normalize
from sgdstat.render.material import Material
from sgdstat.render.merl_lookup import MerlTable
from sgdstat.render.proposal import SeedProposal
from sgdstat.render.sphere import SphereView, render_sphere, render_spheres

RHO_D = (0.6, 0.4, 0.2)
LAMBERT = [dict(rho_d=r, rho_s=0.0, alpha=0.3, F0=0.05, F1=0.0) for r in RHO_D]
GLOSSY = [
    dict(rho_d=0.10, rho_s=0.30, alpha=0.25, F0=0.05, F1=0.0),
    dict(rho_d=0.08, rho_s=0.35, alpha=0.20, F0=0.06, F1=0.0),
    dict(rho_d=0.05, rho_s=0.40, alpha=0.30, F0=0.04, F1=0.0),
]
SGD_LIKE = [dict(rho_d=0.1, rho_s=0.5, alpha=0.05, p=0.5, F0=0.1, F1=0.0)] * 3


def _lambert_exact(env, view):
    return np.asarray(RHO_D) / np.pi * env.irradiance(view.normals)


def _repeats(material, env, resolution, spp, seeds):
    return np.stack(
        [render_sphere(material, env, resolution=resolution, spp=spp, seed=s)[0] for s in seeds]
    )


# --- geometry -------------------------------------------------------------------------


def test_sphere_view_geometry():
    view = SphereView(64)
    assert view.mask.shape == (64, 64)
    assert abs(view.mask.sum() - np.pi * 32**2) < 2 * np.pi * 32
    np.testing.assert_allclose(np.linalg.norm(view.normals, axis=-1), 1.0, rtol=0, atol=1e-12)
    frame = np.stack([view.tangents, view.bitangents, view.normals], axis=1)
    np.testing.assert_allclose(
        frame @ frame.transpose(0, 2, 1), np.broadcast_to(np.eye(3), frame.shape), atol=1e-12
    )
    np.testing.assert_allclose(view.view_local[:, 2], view.normals[:, 2], rtol=0, atol=1e-15)
    np.testing.assert_allclose(np.cross(view.tangents, view.bitangents), view.normals, atol=1e-12)
    # top-left sphere pixel faces up and left, as the image is displayed
    r, c = np.argwhere(view.mask)[0]
    assert r == 0 and view.normals[0, 1] > 0.9


def test_local_world_round_trip():
    view = SphereView(16)
    rng = np.random.default_rng(0)
    w = normalize(rng.normal(size=(len(view.normals), 5, 3)))
    np.testing.assert_allclose(view.to_local(view.to_world(w)), w, rtol=0, atol=1e-12)
    np.testing.assert_allclose(
        view.to_world(view.view_local[:, None, :])[:, 0],
        np.tile([0, 0, 1.0], (len(w), 1)),
        atol=1e-12,
    )


# --- seed proposal --------------------------------------------------------------------


def _proposal_draws(proposal, v, n, seed):
    u = np.random.default_rng(seed).random((n, 3))
    w = proposal.sample(v, u)
    return w, proposal.pdf(w, v)


@pytest.mark.parametrize(
    "params, defensive",
    [(GLOSSY, 0.0), ([dict(p, rho_d=0.0) for p in GLOSSY], 0.0), (SGD_LIKE, 0.5)],
    ids=["mixed", "specular", "defensive"],
)
@pytest.mark.parametrize("theta_v", [0.2, 1.0, 1.4])
def test_proposal_density_integrates_regions_to_their_solid_angle(params, defensive, theta_v):
    proposal = SeedProposal("sgd" if "p" in params[0] else "ggx", params, defensive=defensive)
    v = np.array([np.sin(theta_v), 0.0, np.cos(theta_v)])
    n = 200_000
    w, q = _proposal_draws(proposal, v, n, seed=1)
    up = w[:, 2] > 0
    assert np.all(q[up] > 0)
    mirror = np.array([-v[0], 0.0, v[2]])
    radius = min(
        0.3, 0.9 * (np.pi / 2 - theta_v)
    )  # a cap around the mirror direction, above the horizon
    for region, omega in (
        (up, 2 * np.pi),
        (up & (w @ mirror > np.cos(radius)), 2 * np.pi * (1 - np.cos(radius))),
    ):
        x = np.where(region, 1.0 / np.where(up, q, 1.0), 0.0)
        assert x.mean() == pytest.approx(omega, abs=4.5 * x.std() / np.sqrt(n))


def test_proposal_albedo_agrees_with_sampling_module():
    params = GLOSSY[0]
    proposal = SeedProposal("ggx", [params] * 3)
    theta_o = 0.6
    v = np.array([np.sin(theta_o), 0.0, np.cos(theta_o)])
    n = 100_000
    w, q = _proposal_draws(proposal, v, n, seed=2)
    f = AnalyticBRDF("ggx", [params] * 3)(w, v)[:, 0]
    x = np.where(w[:, 2] > 0, f * np.maximum(w[:, 2], 0) / np.where(q > 0, q, 1.0), 0.0)
    ref = directional_albedo("ggx", params, theta_o, n, 3)
    se = np.hypot(x.std() / np.sqrt(n), ref.stderr)
    assert x.mean() == pytest.approx(ref.value, abs=4.5 * se)


def test_proposal_is_cosine_when_rho_s_is_zero_and_floor_bounds_p_spec():
    lam = SeedProposal("ggx", LAMBERT)
    assert lam.p_diffuse == 1.0
    w = np.array([[0.3, 0.2, np.sqrt(1 - 0.13)]])
    assert lam.pdf(w, np.array([0.0, 0.0, 1.0]))[0] == pytest.approx(w[0, 2] / np.pi, rel=1e-14)
    spec = SeedProposal("sgd", [dict(p, rho_d=0.0) for p in SGD_LIKE], defensive=0.3)
    assert spec.p_diffuse == pytest.approx(0.1, rel=1e-12)  # the cosine third of 0.3
    np.testing.assert_allclose(spec.p_lobe, [0.7 / 3] * 3 + [0.1, 0.1], rtol=1e-12)
    np.testing.assert_allclose(spec.roughness[3:], [0.05, 0.25])


@pytest.mark.parametrize(
    "params, kwargs",
    [
        (LAMBERT[:2], {}),
        ([dict(p, rho_d=0.0) for p in LAMBERT], {}),
        (GLOSSY, dict(defensive=1.5)),
        (GLOSSY, dict(defensive=0.5, defensive_roughness=(0.1, 0.0))),
        ([dict(p, alpha=0.0) for p in GLOSSY], {}),
        ([dict(p, rho_s=np.nan) for p in GLOSSY], {}),
        ([dict(p, alpha=np.inf) for p in GLOSSY], {}),
    ],
)
def test_proposal_rejects_bad_parameters(params, kwargs):
    with pytest.raises(ValueError):
        SeedProposal("ggx", params, **kwargs)


# --- point light: deterministic --------------------------------------------------------


def test_point_light_lambertian_is_exact():
    light = PointLight()
    img, mask = render_sphere(analytic_material("ggx", LAMBERT), light, resolution=32)
    n = SphereView(32).normals
    exact = (
        np.asarray(RHO_D)
        / np.pi
        * light.irradiance_rgb
        * np.maximum(n @ light.unit_direction, 0)[:, None]
    )
    np.testing.assert_allclose(img[mask], exact, rtol=1e-12, atol=1e-15)
    assert np.all(img[~mask] == 0)


def test_point_light_glossy_matches_brdf_of_world_angles():
    light = PointLight(direction=(0.4, 0.3, 0.8))
    img, mask = render_sphere(analytic_material("ggx", GLOSSY), light, resolution=24)
    n = SphereView(24).normals
    to_light = light.unit_direction
    v = np.array([0.0, 0.0, 1.0])
    h = normalize(to_light + v)
    cos_i, cos_h, cos_d = n @ to_light, n @ h, np.full(len(n), to_light @ h)
    th, td = np.arccos(np.clip(cos_h, -1, 1)), np.arccos(np.clip(cos_d, -1, 1))
    # cos theta_i = cos_d cos_h - sin_d cos(phi_d) sin_h  (Rusinkiewicz)
    cos_phi = (cos_d * cos_h - cos_i) / np.maximum(np.sin(td) * np.sin(th), 1e-300)
    pd = np.arccos(np.clip(cos_phi, -1, 1))
    lit = (cos_i > 1e-6) & (np.sin(th) > 1e-6)
    f = np.stack([brdf("ggx", p, th, td, pd) for p in GLOSSY], axis=-1)
    exact = f * light.irradiance_rgb * np.maximum(cos_i, 0)[:, None]
    np.testing.assert_allclose(img[mask][lit], exact[lit], rtol=1e-9)
    assert np.all(img[mask][cos_i <= 0] == 0)


# --- sky: Monte Carlo against analytic results ------------------------------------------


def _pooled_z(estimates, exact):
    """Per-channel pooled z-score of the pixel means and mean squared per-pixel t."""
    k = len(estimates)
    mean = estimates.mean(axis=0)
    se = estimates.std(axis=0, ddof=1) / np.sqrt(k)
    z = np.sum(mean - exact, axis=0) / np.sqrt(np.sum(se**2, axis=0))
    return z, np.mean(((mean - exact) / se) ** 2)


def test_lambertian_sphere_matches_analytic_irradiance_under_sky():
    env = SkyEnvironment()
    res, seeds = 24, range(16)
    view = SphereView(res)
    exact = _lambert_exact(env, view)
    ok = np.all(np.isfinite(exact), axis=1)
    est = _repeats(analytic_material("ggx", LAMBERT), env, res, 16, seeds)[:, view.mask][:, ok]
    z, t2 = _pooled_z(est, exact[ok])
    assert np.all(np.abs(z) < 4.0), z
    assert 0.7 < t2 < 1.6  # t with 15 dof has E[t^2] = 15/13
    rel = np.abs(est.mean(0) / exact[ok] - 1)
    assert np.median(rel) < 0.02


def test_measured_lambertian_table_with_glossy_proposal_is_unbiased():
    env = SkyEnvironment()
    res = 20
    table = MerlTable(
        np.broadcast_to((np.asarray(RHO_D) / np.pi)[:, None, None, None], (3, 4, 4, 8))
    )
    material = Material(table, SeedProposal("sgd", SGD_LIKE, defensive=0.5))
    view = SphereView(res)
    exact = _lambert_exact(env, view)
    ok = np.all(np.isfinite(exact), axis=1)
    est = _repeats(material, env, res, 16, range(16))[:, view.mask][:, ok]
    z, t2 = _pooled_z(est, exact[ok])
    assert np.all(np.abs(z) < 4.0), z
    assert 0.6 < t2 < 1.8


def test_lambertian_error_falls_as_inverse_square_root_of_samples():
    env = SkyEnvironment()
    res = 16
    view = SphereView(res)
    exact = _lambert_exact(env, view)
    ok = np.all(np.isfinite(exact), axis=1)
    material = analytic_material("ggx", LAMBERT)
    spps = np.array([4, 16, 64, 256])
    rms = []
    for spp in spps:
        est = _repeats(material, env, res, int(spp), range(100, 104))[:, view.mask][:, ok]
        rms.append(np.sqrt(np.mean((est / exact[ok] - 1) ** 2)))
    slope = np.polyfit(np.log(spps), np.log(rms), 1)[0]
    assert abs(slope + 0.5) < 0.15, (slope, rms)


# the fit's own seed proposal, and a foreign one as render_comparison shares between the
# data and every fit: another model's lobe, twice as rough, made defensive
FOREIGN = SeedProposal("sgd", [dict(p, p=0.8, alpha=0.5) for p in GLOSSY], defensive=0.5)


@pytest.mark.parametrize("proposal", ["own", "foreign"])
def test_glossy_sky_render_matches_quadrature_at_a_few_pixels(proposal):
    env = SkyEnvironment()
    res = 10
    view = SphereView(res)
    f_eval = AnalyticBRDF("ggx", GLOSSY)
    material = analytic_material("ggx", GLOSSY)
    if proposal == "foreign":
        material = Material(f_eval, FOREIGN)
    est = _repeats(material, env, res, 128, range(32))[:, view.mask]
    # pixels: the sun's highlight, facing the sun, the bottom edge, facing away from the sun
    s = normalize(env.sun_direction)
    n = view.normals
    picks = [
        int(np.argmax(n @ normalize(s + [0, 0, 1.0]))),
        int(np.argmax(n @ s)),
        int(np.argmin(n[:, 1])),
        int(np.argmin(n @ s)),
    ]
    assert len(set(picks)) == 4
    n_t, n_p = 200, 400
    theta = (np.arange(n_t) + 0.5) * (np.pi / 2 / n_t)
    phi = (np.arange(n_p) + 0.5) * (2 * np.pi / n_p)
    th, ph = np.meshgrid(theta, phi, indexing="ij")
    local = np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], -1).reshape(
        -1, 3
    )
    dw = (np.sin(th) * (np.pi / 2 / n_t) * (2 * np.pi / n_p)).reshape(-1)
    x, wx = np.polynomial.legendre.leggauss(48)
    t = 0.5 * env.sun_radius * (x + 1)
    phi_cap = (np.arange(64) + 0.5) * (2 * np.pi / 64)
    tt, pp = np.meshgrid(t, phi_cap, indexing="ij")
    e1 = normalize(np.cross(s, [1.0, 0, 0]))
    e2 = np.cross(s, e1)
    cap = (
        (np.sin(tt) * np.cos(pp))[..., None] * e1
        + (np.sin(tt) * np.sin(pp))[..., None] * e2
        + np.cos(tt)[..., None] * s
    ).reshape(-1, 3)
    dcap = ((0.5 * env.sun_radius * wx)[:, None] * np.sin(tt) * (2 * np.pi / len(phi_cap))).reshape(
        -1
    )
    for p in picks:
        sel = slice(p, p + 1)
        wo = view.view_local[p]
        world = view.to_world(local[None], sel)[0]
        sky = np.einsum("i,ik->k", dw * local[:, 2], f_eval(local, wo) * env.sky_radiance(world))
        cap_local = view.to_local(cap[None], sel)[0]
        sun = np.einsum(
            "i,ik->k",
            dcap * np.maximum(cap_local[:, 2], 0),
            f_eval(cap_local, wo) * env.sun_radiance,
        )
        ref = sky + sun
        mean, se = est[:, p].mean(0), est[:, p].std(0, ddof=1) / np.sqrt(len(est))
        assert np.all(np.abs(mean - ref) < 5 * se + 2e-3 * ref), (p, mean, ref, se)


def test_renders_are_deterministic_in_the_seed():
    material = analytic_material("ggx", GLOSSY)
    env = SkyEnvironment()
    a = render_sphere(material, env, resolution=12, spp=4, seed=5)[0]
    b = render_sphere(material, env, resolution=12, spp=4, seed=5)[0]
    c = render_sphere(material, env, resolution=12, spp=4, seed=6)[0]
    np.testing.assert_array_equal(a, b)
    assert np.any(a != c)


def test_render_argument_errors():
    material = analytic_material("ggx", GLOSSY)
    with pytest.raises(ValueError):
        render_sphere(material, SkyEnvironment(), resolution=8, spp=0)
    with pytest.raises(TypeError):
        render_sphere(material, object(), resolution=8)
    with pytest.raises(ValueError):
        AnalyticBRDF("ggx", GLOSSY[:1])
    with pytest.raises(ValueError):
        AnalyticBRDF("ggx", [dict(p, F0=np.nan) for p in GLOSSY])
    with pytest.raises(ValueError):
        render_sphere(material, SkyEnvironment(), resolution=8, sun_spp=-1)


def test_render_spheres_share_samples_and_angles():
    """One call renders each BRDF as its own render_sphere call with the same proposal
    would (analytic BRDFs of different models share one geometry); a plain callable and
    an at_angles object of the same BRDF agree."""
    env = SkyEnvironment()
    glossy, other = AnalyticBRDF("ggx", GLOSSY), AnalyticBRDF("ggx", LAMBERT)
    sgd = AnalyticBRDF("sgd", SGD_LIKE)
    brdfs = {"glossy": glossy, "plain": lambda wi, wo: glossy(wi, wo), "other": other,
             "sgd": sgd}
    images, mask = render_spheres(brdfs, FOREIGN, env, resolution=16, spp=8, seed=2)
    np.testing.assert_array_equal(images["glossy"], images["plain"])
    for label, f in (("glossy", glossy), ("other", other), ("sgd", sgd)):
        alone, mask_alone = render_sphere(Material(f, FOREIGN), env, resolution=16, spp=8, seed=2)
        np.testing.assert_allclose(images[label], alone, rtol=1e-12, atol=0)
        np.testing.assert_array_equal(mask, mask_alone)
    point, _ = render_spheres(brdfs, FOREIGN, PointLight(), resolution=16)
    np.testing.assert_allclose(
        point["other"], render_sphere(Material(other, FOREIGN), PointLight(), resolution=16)[0]
    )
    with pytest.raises(ValueError, match="at least one"):
        render_spheres({}, FOREIGN, env)
