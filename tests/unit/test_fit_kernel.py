"""The compiled fit objective (:mod:`sgdstat.fit.kernel`) against independent routes.

* value against the NumPy likelihood (``Likelihood.objective``);
* gradient and Hessian against CasADi's AD of the symbolic MX objective (the
  ``"symbolic"`` engine) and the gradient against central differences of the NumPy
  objective, for every model and likelihood kind;
* the SGD table's coefficient derivatives against CasADi AD of its MX coefficients;
* IPOPT fits with both engines reach the same optimum;
* the portable scalar build of the kernel agrees with the vector build;
* without a working compiler ``engine="auto"`` falls back with a warning and
  ``engine="compiled"`` fails with a clear message.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from sgdstat.backend import CASADI, NUMPY
from sgdstat.data.reference import published_params
from sgdstat.data.synth import NoiseModel, params_from_sgd, synthesize
from sgdstat.fit import kernel, simd
from sgdstat.fit.batch_kernel import BatchLoglike
from sgdstat.fit.ipopt import IpoptProblem
from sgdstat.fit.likelihood import Likelihood
from sgdstat.fit.mle import fit_channel
from sgdstat.models.sgd_table_cache import get_table

pytestmark = pytest.mark.skipif(kernel.compiler() is None, reason="needs a C compiler")

MODELS = ("sgd", "beckmann", "ggx")
KINDS = ("gaussian_cbrt", "student_t_cbrt", "gaussian_log")


def _likelihood(model, kind, material="alum-bronze", channel="green", dims=(10, 10, 20)):
    truth = params_from_sgd(model, published_params(material, channel))
    data = synthesize(model, truth, dims=dims,
                      noise=NoiseModel(kind="lognormal", sigma=0.03), seed=4)
    return Likelihood(data.channel(0), model, kind), truth


def _points(lik, truth, n=3, seed=0):
    """Box points around the truth (noise parameters at plausible values)."""
    space = lik.space
    nat = {**truth, "sigma": 0.04, "nu": 6.0}
    base = space.to_box({k: nat[k] for k in space.names})
    rng = np.random.default_rng(seed)
    lo, hi = space.box_bounds()
    out = []
    while len(out) < n:
        y = np.clip(base + 0.05 * rng.standard_normal(base.size), lo + 1e-6, hi - 1e-6)
        if np.isfinite(lik.objective(space.box_to_natural(y))):
            out.append(y)
    return out


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("model", MODELS)
def test_compiled_matches_numpy_and_symbolic_ad(model, kind):
    lik, truth = _likelihood(model, kind)
    compiled = kernel.CompiledObjective(lik)
    symbolic = IpoptProblem(lik, lik.space.names, engine="symbolic")
    for y in _points(lik, truth):
        f, g, h = compiled.evaluate(y)
        assert f == pytest.approx(float(lik.objective(lik.space.box_to_natural(y))), rel=1e-12)
        g_ref, h_ref = symbolic.gradient(y), symbolic.hessian(y)
        np.testing.assert_allclose(g, g_ref, rtol=0, atol=1e-11 * np.max(np.abs(g_ref)))
        np.testing.assert_allclose(h, h_ref, rtol=0, atol=1e-11 * np.max(np.abs(h_ref)))
        np.testing.assert_array_equal(h, h.T)


@pytest.mark.parametrize("model", MODELS)
def test_compiled_gradient_matches_central_differences(model):
    kind = "student_t_cbrt"  # every coordinate enters the objective
    lik, truth = _likelihood(model, kind)
    compiled = kernel.CompiledObjective(lik)
    y = _points(lik, truth, n=1, seed=3)[0]
    _, g, h = compiled.evaluate(y)

    def f(v):
        return float(lik.objective(lik.space.box_to_natural(v)))

    step = 1e-6
    fd = np.empty_like(y)
    fd_h = np.empty((y.size, y.size))
    for j in range(y.size):
        e = np.zeros_like(y)
        e[j] = step
        fd[j] = (f(y + e) - f(y - e)) / (2 * step)
        fd_h[:, j] = (compiled.evaluate(y + e)[1] - compiled.evaluate(y - e)[1]) / (2 * step)
    np.testing.assert_allclose(g, fd, rtol=0, atol=1e-6 * np.max(np.abs(fd)))
    np.testing.assert_allclose(h, fd_h, rtol=0, atol=1e-6 * np.max(np.abs(fd_h)))


def test_memo_is_per_point():
    lik, truth = _likelihood("sgd", "gaussian_cbrt")
    compiled = kernel.CompiledObjective(lik)
    y0, y1 = _points(lik, truth, n=2)
    f0, g0, h0 = (np.copy(v) for v in compiled.evaluate(y0))
    f1 = compiled.evaluate(y1)[0]
    assert f1 != f0
    again = compiled.evaluate(y0)
    assert again[0] == f0
    np.testing.assert_array_equal(again[1], g0)
    np.testing.assert_array_equal(again[2], h0)


@pytest.mark.parametrize("alpha,p", [(0.0148, 0.458), (1e-4, 0.1), (0.5, 1.9), (0.3, 4.0)])
def test_table_coefficient_derivatives_match_casadi_ad(alpha, p):
    table = get_table()
    a, q = ca.MX.sym("alpha"), ca.MX.sym("p")
    c = table.coefficients(a, q, xp=CASADI)
    c_a, c_p = ca.jacobian(c, a), ca.jacobian(c, q)
    cols = [c, c_a, c_p, ca.jacobian(c_a, a), ca.jacobian(c_a, q), ca.jacobian(c_p, q)]
    ref = np.asarray(ca.Function("d", [a, q], [ca.horzcat(*cols)])(alpha, p)).T
    got = table.coefficient_derivatives(alpha, p)
    for k in range(6):
        scale = max(np.max(np.abs(ref[k])), 1e-300)
        assert np.max(np.abs(got[k] - ref[k])) <= 1e-9 * scale, k


@pytest.mark.parametrize("model", ["sgd", "beckmann"])
def test_engines_reach_the_same_optimum(model):
    truth = params_from_sgd(model, published_params("blue-rubber", "blue"))
    data = synthesize(model, truth, dims=(16, 16, 32),
                      noise=NoiseModel(kind="lognormal", sigma=0.02), seed=2)
    res = {eng: fit_channel(data.channel(0), model, subsample=2000, intermediate=None,
                            engine=eng) for eng in ("compiled", "symbolic")}
    assert res["compiled"].extra["engine"] == "compiled"
    assert res["symbolic"].extra["engine"] == "symbolic"
    assert all(r.success for r in res.values())
    assert res["compiled"].objective == pytest.approx(res["symbolic"].objective, rel=1e-9)
    for k in truth:
        assert res["compiled"].params[k] == pytest.approx(res["symbolic"].params[k],
                                                          rel=1e-5, abs=1e-9), k
    cov = np.asarray(res["symbolic"].covariance)
    np.testing.assert_allclose(res["compiled"].covariance, cov, rtol=0,
                               atol=1e-6 * np.max(np.abs(cov)))


def test_no_compiler_falls_back_or_fails_clearly(monkeypatch, tmp_path):
    monkeypatch.setenv("SGDSTAT_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("CC", str(tmp_path / "no-such-compiler"))
    monkeypatch.setattr(kernel, "_KERNELS", {})
    monkeypatch.setattr(simd, "_BUILT", {})
    lik, _ = _likelihood("ggx", "gaussian_log", dims=(6, 6, 12))
    with pytest.raises(kernel.KernelUnavailable, match="no-such-compiler"):
        IpoptProblem(lik, lik.space.model_names, engine="compiled")
    with pytest.warns(RuntimeWarning, match="symbolic CasADi objective"):
        prob = IpoptProblem(lik, lik.space.model_names, engine="auto")
    assert prob.engine == "symbolic"
    with pytest.raises(ValueError, match="unknown fit engine"):
        IpoptProblem(lik, lik.space.model_names, engine="fast")


def test_unwritable_cache_compiles_into_a_private_folder(monkeypatch, tmp_path):
    blocker = tmp_path / "cache"
    blocker.write_text("a file where the cache folder should be")
    monkeypatch.setenv("SGDSTAT_CACHE_DIR", str(blocker))
    monkeypatch.setattr(kernel, "_KERNELS", {})
    monkeypatch.setattr(simd, "_BUILT", {})
    lik, truth = _likelihood("beckmann", "gaussian_cbrt", dims=(6, 6, 12))
    compiled = kernel.CompiledObjective(lik)
    y = _points(lik, truth, n=1)[0]
    assert compiled.evaluate(y)[0] == pytest.approx(
        float(lik.objective(lik.space.box_to_natural(y))), rel=1e-12)


def test_scalar_build_tier_gives_the_same_objective(monkeypatch, tmp_path):
    """The portable scalar build (no libmvec, no -march) agrees with the vector build."""

    monkeypatch.setenv("SGDSTAT_CACHE_DIR", str(tmp_path))
    lik, truth = _likelihood("sgd", "student_t_cbrt")
    y = _points(lik, truth, n=1, seed=5)[0]
    vector = kernel.CompiledObjective(lik).evaluate(y)
    real = simd.compile_source

    def no_vector_math(source, stem, flags, *, libs):
        if "-lmvec" in libs:
            raise kernel.KernelUnavailable("libmvec refused")
        return real(source, stem, flags, libs=libs)

    monkeypatch.setattr(simd, "compile_source", no_vector_math)
    monkeypatch.setattr(simd, "_BUILT", {})
    scalar = kernel.CompiledObjective(lik)
    assert scalar.objective.vector_math == () and scalar.objective.flags == ()
    for a, b in zip(scalar.evaluate(y), vector, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-13 * np.max(np.abs(b)))



def test_g1_design_uses_the_numpy_angles_of_the_traced_calls(monkeypatch):
    """The kernel's G1 design rows come from the NumPy model's (theta_i, theta_o), checked
    against the traced G1 arguments; angles in another order are refused."""
    from sgdstat.models.cook_torrance import Geometry

    lik, _ = _likelihood("sgd", "gaussian_cbrt")
    geo = lik.geometry()
    design = get_table().design(geo.theta_i)
    compiled = kernel.CompiledObjective(lik)
    n = lik.n
    np.testing.assert_array_equal(compiled.rows[0, :n], design.indices[::4])
    np.testing.assert_array_equal(compiled.b[:4, :n], design.data.reshape(-1, 4).T)
    swapped = Geometry(lik.theta_h, lik.theta_d, lik.phi_d, NUMPY)
    swapped.theta_i, swapped.theta_o = geo.theta_o, geo.theta_i
    other, _ = _likelihood("sgd", "gaussian_cbrt")
    monkeypatch.setattr(other, "geometry", lambda: swapped)
    monkeypatch.setattr(kernel, "_LAYOUTS", type(kernel._LAYOUTS)())  # no cached layout
    with pytest.raises(RuntimeError, match="theta_i, theta_o"):
        kernel.CompiledObjective(other)


@pytest.mark.parametrize("model", ["sgd", "beckmann"])
def test_angle_layout_is_shared_by_channels_and_equals_a_fresh_build(model, monkeypatch):
    """Two channels of the same samples share one read-only angle layout (features, G1
    design rows); the objective from the shared layout equals one built from scratch."""
    truth = params_from_sgd(model, published_params("alum-bronze", "green"))
    data = synthesize(model, truth, dims=(10, 10, 20),
                      noise=NoiseModel(kind="lognormal", sigma=0.03), seed=4)
    red, blue = (Likelihood(data.channel(c), model, "gaussian_cbrt") for c in (0, 2))
    monkeypatch.setattr(kernel, "_LAYOUTS", type(kernel._LAYOUTS)())
    first = kernel.CompiledObjective(red)
    second = kernel.CompiledObjective(blue)
    assert second.feat is first.feat and second.rows is first.rows
    assert not second.feat.flags.writeable
    assert not np.array_equal(second.data, first.data)  # the data columns are the channel's
    y = _points(blue, truth, n=1)[0]
    shared = second.evaluate(y)
    monkeypatch.setattr(kernel, "_LAYOUTS", type(kernel._LAYOUTS)())
    fresh = kernel.CompiledObjective(blue).evaluate(y)
    for a, b in zip(shared, fresh, strict=True):
        np.testing.assert_array_equal(a, b)
    batch = BatchLoglike(blue)  # walker-major layout: its own cache entry
    assert batch.feat.shape == first.feat.T[: blue.n].shape
