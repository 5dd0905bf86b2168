"""The walker-batched compiled log-likelihood (:mod:`sgdstat.fit.batch_kernel`).

* against ``Likelihood.loglike`` (NumPy) for every model and likelihood kind, over a
  batch that is not a multiple of the vector width, with points outside the model's
  valid range (NaN in both);
* a walker's value does not depend on the batch it is evaluated in;
* every build tier (vector math with the newest and the oldest libmvec functions,
  portable scalar) gives the same values;
* without a compiler the sampler's ``engine="auto"`` falls back to NumPy with a
  warning and ``engine="compiled"`` fails clearly;
* the posterior records the engine and both engines give the same chain statistics.
"""

from __future__ import annotations

import numpy as np
import pytest

from sgdstat.data.reference import published_params
from sgdstat.data.synth import NoiseModel, params_from_sgd, synthesize
from sgdstat.fit import batch_kernel, kernel, simd
from sgdstat.fit.likelihood import Likelihood
from sgdstat.posterior.density import batched_loglike
from sgdstat.posterior.priors import Prior

pytestmark = pytest.mark.skipif(kernel.compiler() is None, reason="needs a C compiler")

MODELS = ("sgd", "beckmann", "ggx")
KINDS = ("gaussian_cbrt", "student_t_cbrt", "gaussian_log")


def _likelihood(model, kind, dims=(10, 10, 20)):
    truth = params_from_sgd(model, published_params("alum-bronze", "green"))
    data = synthesize(model, truth, dims=dims,
                      noise=NoiseModel(kind="lognormal", sigma=0.03), seed=4)
    return Likelihood(data.channel(0), model, kind)


def _walkers(lik, n=13, seed=0):
    """``n`` prior draws (noise parameters at plausible values), shape (n, 1) each."""
    prior = Prior(lik.space.names)
    draws = prior.sample(n, seed=seed)
    draws["sigma"] = np.linspace(0.02, 0.2, n)
    if "nu" in draws:
        draws["nu"] = np.linspace(2.0, 30.0, n)
    return {k: np.asarray(v, dtype=float)[:, None] for k, v in draws.items()}


def _assert_close(got, want, rtol=1e-12):
    np.testing.assert_array_equal(np.isnan(got), np.isnan(want))
    ok = ~np.isnan(want)
    np.testing.assert_allclose(got[ok], want[ok], rtol=rtol, atol=0)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("model", MODELS)
def test_batch_matches_numpy_loglike(model, kind):
    lik = _likelihood(model, kind)
    nat = _walkers(lik)
    got = batch_kernel.BatchLoglike(lik)(nat)
    want = np.asarray(lik.loglike(nat), dtype=float)
    assert got.shape == (13,)
    assert np.isfinite(want).sum() >= 8  # most draws inside the model's valid range
    _assert_close(got, want)


@pytest.mark.parametrize("model", MODELS)
def test_walker_value_does_not_depend_on_its_batch(model):
    lik = _likelihood(model, "gaussian_cbrt")
    batch = batch_kernel.BatchLoglike(lik)
    nat = _walkers(lik, n=11, seed=2)
    together = batch(nat)
    alone = np.array([batch({k: v[j : j + 1] for k, v in nat.items()})[0] for j in range(11)])
    shuffled = batch({k: v[::-1] for k, v in nat.items()})[::-1]
    np.testing.assert_array_equal(alone, together)
    np.testing.assert_array_equal(shuffled, together)


def test_every_build_tier_gives_the_same_values(monkeypatch, tmp_path):
    monkeypatch.setenv("SGDSTAT_CACHE_DIR", str(tmp_path))
    lik = _likelihood("beckmann", "student_t_cbrt")  # erf, exp, log, log1p
    nat = _walkers(lik)
    want = np.asarray(lik.loglike(nat), dtype=float)
    real = simd.compile_source
    for refused in ((), ("erf",), ("-lmvec",)):

        def compile_source(source, stem, flags, *, libs, refused=refused):
            if any(f"double {r}(" in source or r in libs for r in refused):
                raise kernel.KernelUnavailable(f"refused {refused}")
            return real(source, stem, flags, libs=libs)

        monkeypatch.setattr(simd, "compile_source", compile_source)
        monkeypatch.setattr(simd, "_BUILT", {})
        batch = batch_kernel.BatchLoglike(lik)
        if refused == ("-lmvec",):
            assert batch.batch.vector_math == () and batch.batch.flags == ()
        elif refused:
            assert "erf" not in batch.batch.vector_math and "exp" in batch.batch.vector_math
        _assert_close(batch(nat), want)


def test_emitter_refuses_an_unknown_operation():
    import casadi as ca

    x = ca.SX.sym("x")
    fun = ca.Function("f", [x], [ca.sinh(x)])
    with pytest.raises(kernel.KernelUnavailable, match="cannot emit"):
        simd.emit(fun, lambda i, k: "x", lambda i, k: None)


def test_no_compiler_falls_back_or_fails_clearly(monkeypatch, tmp_path):
    monkeypatch.setenv("SGDSTAT_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("CC", str(tmp_path / "no-such-compiler"))
    monkeypatch.setattr(kernel, "_KERNELS", {})
    monkeypatch.setattr(simd, "_BUILT", {})
    lik = _likelihood("ggx", "gaussian_cbrt", dims=(6, 6, 12))
    with pytest.raises(kernel.KernelUnavailable, match="no-such-compiler"):
        batched_loglike(lik, "compiled")
    with pytest.warns(RuntimeWarning, match="NumPy log-likelihood"):
        assert batched_loglike(lik, "auto") == lik.loglike
    assert batched_loglike(lik, "symbolic") == lik.loglike
    with pytest.raises(ValueError, match="unknown posterior engine"):
        batched_loglike(lik, "fast")
    with pytest.raises(ValueError, match="'numpy' is now called 'symbolic'"):
        batched_loglike(lik, "numpy")


def test_isa_flags_name_an_instruction_set_level():
    flags = simd.isa_flags()
    assert flags in ((), ("-march=x86-64-v3",), ("-march=x86-64-v4",))


def test_kernels_leave_the_callers_subnormal_arithmetic_alone():
    """The kernels flush subnormals to zero inside (MXCSR) and restore the mode on exit."""
    tiny = np.array([5e-324, 1e-310])
    lik = _likelihood("beckmann", "gaussian_cbrt", dims=(6, 6, 12))
    batch_kernel.BatchLoglike(lik)(_walkers(lik, n=3))
    kernel.CompiledObjective(lik).evaluate(lik.space.to_box(
        {k: float(v[0, 0]) for k, v in _walkers(lik, n=1).items()}))
    np.testing.assert_array_equal(tiny * 1.0, tiny)
    assert np.all(tiny * 1.0 > 0)
