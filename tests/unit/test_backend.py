"""The two array namespaces agree on the functions formulas use."""

import casadi as ca
import numpy as np
import pytest
from scipy import sparse

from sgdstat.backend import CASADI, NUMPY, namespace_for


def _casadi_eval(fn, x):
    s = ca.MX.sym("s", x.size)
    return np.asarray(ca.Function("f", [s], [fn(s)])(x)).ravel()


@pytest.mark.parametrize("name", ["exp", "expm1", "log1p", "sqrt", "sin", "cos", "tan",
                                  "arctan", "tanh", "erf", "abs", "cbrt"])
def test_elementwise_functions_agree(name):
    x = np.linspace(0.01, 0.99, 25) if name != "cbrt" else np.linspace(-30.0, 30.0, 25)
    np.testing.assert_allclose(_casadi_eval(getattr(CASADI, name), x), getattr(NUMPY, name)(x),
                               rtol=1e-14, atol=1e-300)


def test_cbrt_is_the_real_odd_cube_root():
    x = np.array([-27.0, -1e-300, 0.0, 1e-300, 8.0, 2.0])
    # x ** (1/3) carries the rounding of 1/3 times |ln x| (~2.6e-14 at 1e-300)
    expected = np.sign(x) * np.abs(x) ** (1.0 / 3.0)
    np.testing.assert_allclose(NUMPY.cbrt(x), expected, rtol=5e-14)
    np.testing.assert_allclose(_casadi_eval(CASADI.cbrt, x), expected, rtol=5e-14)
    np.testing.assert_allclose(NUMPY.cbrt(x) ** 3, x, rtol=1e-15)


def test_where_clip_and_sparse_matvec():
    x = np.array([-2.0, 0.5, 3.0])
    np.testing.assert_array_equal(_casadi_eval(lambda s: CASADI.clip(s, 0.0, 1.0), x),
                                  NUMPY.clip(x, 0.0, 1.0))
    a = sparse.random(7, 3, density=0.5, random_state=0, format="csr")
    v = np.array([1.0, -2.0, 0.5])
    s = ca.MX.sym("v", 3)
    got = np.asarray(ca.Function("m", [s], [CASADI.matvec(a, s)])(v)).ravel()
    np.testing.assert_allclose(got, NUMPY.matvec(a, v), rtol=1e-15)


def test_namespace_for():
    assert namespace_for(1.0, np.ones(2)) is NUMPY
    assert namespace_for(np.ones(2), ca.MX.sym("x")) is CASADI
