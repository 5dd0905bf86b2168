"""The compiled CasADi kernels of ``benchmarks/bench_brdf.py`` against the NumPy model.

The benchmark's timings only mean something if its compiled rho and Jacobian are the
model: values against :func:`sgdstat.models.cook_torrance.brdf` (NumPy) and the
Jacobian against central differences of it, on a spread of MERL bins. Needs a C compiler.
"""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from sgdstat.fit.kernel import compiler
from sgdstat.models.cook_torrance import brdf

pytestmark = pytest.mark.skipif(compiler() is None, reason="needs a C compiler")

_PATH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_brdf.py"


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("bench_brdf", _PATH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("model", ["sgd", "beckmann", "ggx"])
def test_compiled_rho_and_jacobian_match_numpy(bench, model):
    th, td, pd = bench.merl_grid()
    idx = np.random.default_rng(3).choice(th.size, 3000, replace=False)
    ang = (th[idx], td[idx], pd[idx])
    params = bench.PARAMS[model]
    comp = bench.CompiledBRDF(model, *ang)
    rho = comp.evaluate(params).copy()
    ref = brdf(model, params, *ang)
    np.testing.assert_allclose(rho, ref, rtol=1e-12, atol=0.0)
    _, jac = comp.evaluate(params, jacobian=True)
    for j, name in enumerate(comp.names):
        h = 1e-6 * max(abs(params[name]), 1e-3)
        fd = (brdf(model, {**params, name: params[name] + h}, *ang)
              - brdf(model, {**params, name: params[name] - h}, *ang)) / (2 * h)
        scale = np.max(np.abs(fd))
        assert np.max(np.abs(jac[:, j] - fd)) <= 1e-6 * scale, name
