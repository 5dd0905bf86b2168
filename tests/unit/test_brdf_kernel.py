"""The compiled BRDF of the renders (:mod:`sgdstat.render.brdf_kernel`) against NumPy.

* SGD, Beckmann and GGX with three parameter sets each, from the ends of the fitter's box
  (SGD ``alpha`` 1e-6 with ``p`` 4, Beckmann ``m`` and GGX ``alpha`` 1e-4) to broad lobes,
  at 60,000 direction pairs, a third of the directions within 1e-9 to 0.3 rad of the
  horizon, some at the normal and some below the horizon: relative 1e-12, except values
  below 1e-290 1/sr (the loop flushes subnormal intermediates to zero, as the fit kernels
  do). Seen: 5.7e-13 for values near 1e-274 (an ``exp`` of about -630, whose argument's
  last-bit differences between the vector math library and NumPy are 7e-14 relative in
  the result), 1e-14 for values above 1e-100;
* sky and point-light renders with the two engines agree to 1e-12;
* without a compiler ``engine="auto"`` falls back to NumPy with a warning and
  ``engine="compiled"`` fails; an unknown engine is an error.
"""

from __future__ import annotations

import numpy as np
import pytest

from sgdstat.fit.cbuild import KernelUnavailable, compiler
from sgdstat.geometry import half_diff_above, spherical_to_dir
from sgdstat.render import brdf_kernel
from sgdstat.render.analytic import AnalyticBRDF, rgb_geometry
from sgdstat.render.lighting import PointLight, SkyEnvironment
from sgdstat.render.proposal import SeedProposal
from sgdstat.render.sphere import render_spheres

needs_compiler = pytest.mark.skipif(compiler() is None, reason="needs a C compiler")

SHARED = [dict(rho_d=0.1, rho_s=0.5, F0=0.05, F1=0.01),
          dict(rho_d=0.0, rho_s=2.0, F0=1.0, F1=-1.0),
          dict(rho_d=0.3, rho_s=0.01, F0=0.0, F1=0.0)]
LOBES = {
    "sgd": [dict(alpha=1e-6, p=4.0), dict(alpha=0.05, p=0.0), dict(alpha=1.5, p=1.3)],
    "beckmann": [dict(m=1e-4), dict(m=0.1), dict(m=1.5)],
    "ggx": [dict(alpha=1e-4), dict(alpha=0.1), dict(alpha=1.5)],
}


def _params(model):
    return [dict(s, **lobe) for s, lobe in zip(SHARED, LOBES[model], strict=True)]


def _thetas(rng, n):
    """Polar angles: uniform, a third grazing (1e-9 to 0.3 rad from the horizon), 50 at
    the normal and 50 below the horizon."""
    theta = rng.uniform(0.0, np.pi / 2, n)
    k = n // 3
    theta[:k] = np.pi / 2 - np.exp(rng.uniform(np.log(1e-9), np.log(0.3), k))
    theta[k:k + 50] = 0.0
    theta[k + 50:k + 100] = np.pi / 2 + rng.uniform(0.0, 0.1, 50)
    return theta


@needs_compiler
@pytest.mark.parametrize("model", ["sgd", "beckmann", "ggx"])
def test_compiled_brdf_equals_the_numpy_route(model):
    rng = np.random.default_rng(5)
    n = 60_000
    wi = spherical_to_dir(_thetas(rng, n), rng.uniform(-np.pi, np.pi, n))
    wo = spherical_to_dir(_thetas(rng, n), rng.uniform(-np.pi, np.pi, n))
    above, theta_h, theta_d, phi_d = half_diff_above(wi, wo)
    geometry = rgb_geometry(theta_h, theta_d, phi_d)
    fast = AnalyticBRDF(model, _params(model), engine="compiled")
    slow = AnalyticBRDF(model, _params(model), engine="symbolic")
    assert (fast.engine, slow.engine) == ("compiled", "symbolic")
    got, ref = fast.at_geometry(above, geometry), slow.at_geometry(above, geometry)
    assert got.shape == ref.shape == (n, 3)
    assert np.all(np.isfinite(ref))
    assert np.sum(np.abs(ref) > 1e-290) > 0.6 * ref.size  # most values are tested relatively
    np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-290)
    np.testing.assert_array_equal(got[~above], 0.0)
    peak = above & (theta_h < 1e-3)
    assert peak.sum() > 10 and np.all(got[peak, 1] > 0)  # specular peaks (rho_d = 0) tested
    # the direction route; a short batch runs the loop's scalar remainder (libm, not the
    # vector math library), so the last bit may differ
    np.testing.assert_allclose(fast(wi[:5], wo[:5]), got[:5], rtol=1e-14, atol=0)


@needs_compiler
@pytest.mark.parametrize("lighting", [SkyEnvironment(), PointLight()], ids=["sky", "point"])
def test_renders_of_both_engines_agree(lighting):
    params = {m: [dict(s, **LOBES[m][1]) for s in SHARED[:1] * 3] for m in LOBES}
    proposal = SeedProposal("sgd", params["sgd"], defensive=0.5)
    images = {
        engine: render_spheres({m: AnalyticBRDF(m, p, engine=engine) for m, p in params.items()},
                               proposal, lighting, resolution=20, spp=8, seed=3)[0]
        for engine in ("compiled", "symbolic")
    }
    for m in params:
        assert np.any(images["symbolic"][m] > 0)
        np.testing.assert_allclose(images["compiled"][m], images["symbolic"][m], rtol=1e-12,
                                   atol=0)


def test_no_compiler_falls_back_or_fails_clearly(monkeypatch, tmp_path):
    monkeypatch.setenv("SGDSTAT_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("CC", str(tmp_path / "no-such-compiler"))
    monkeypatch.setattr(brdf_kernel, "_BUILT", {})
    params = _params("ggx")
    with pytest.warns(RuntimeWarning, match="the BRDF is evaluated with NumPy"):
        assert AnalyticBRDF("ggx", params).engine == "symbolic"
    with pytest.raises(KernelUnavailable, match="no-such-compiler"):
        AnalyticBRDF("ggx", params, engine="compiled")
    assert AnalyticBRDF("ggx", params, engine="symbolic").engine == "symbolic"
    with pytest.raises(ValueError, match="unknown render engine 'fast'"):
        AnalyticBRDF("ggx", params, engine="fast")
