"""ParameterSpace: round trips, constraints, boundaries, Jacobians vs finite differences."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from sgdstat.backend import CASADI
from sgdstat.fit.transforms import NOISE_PARAMS, parameter_space
from sgdstat.models.registry import names

SPACES = [(m, k) for m in names() for k in NOISE_PARAMS]


def _random_natural(space, rng, n):
    """Random feasible natural values (interior), shape (n,) each."""
    out = {}
    for name in space.names:
        lo, hi = space.bounds[name]
        if math.isfinite(hi):
            if name in ("alpha", "m", "nu"):
                out[name] = np.exp(rng.uniform(math.log(lo), math.log(hi), n))
            else:
                out[name] = rng.uniform(lo, hi, n)
        else:
            out[name] = lo + rng.exponential(1.0, n) + 1e-3
    out["F1"] = out["F0"] - 1.0 + rng.exponential(0.5, n) + 1e-3
    return out


@pytest.mark.parametrize("model,kind", SPACES)
def test_round_trip_interior(model, kind):
    space = parameter_space(model, kind)
    rng = np.random.default_rng(1)
    nat = _random_natural(space, rng, 50)
    z = space.to_unconstrained(nat)
    assert z.shape == (50, space.ndim)
    back = space.to_natural(z)
    for n in space.names:
        np.testing.assert_allclose(back[n], nat[n], rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("model,kind", SPACES)
def test_every_z_is_feasible(model, kind):
    space = parameter_space(model, kind)
    z = np.random.default_rng(2).normal(0.0, 4.0, (200, space.ndim))
    nat = space.to_natural(z)
    for n in space.names:
        lo, hi = space.bounds[n]
        assert np.all(nat[n] >= lo) and np.all(nat[n] <= hi)
    assert np.all(nat["F0"] - nat["F1"] <= space.fresnel_max + 1e-12)


def test_on_bound_is_moved_into_interior():
    space = parameter_space("sgd", "gaussian_cbrt")
    nat = {"rho_d": 0.1, "rho_s": 0.0, "alpha": 1e-6, "p": 0.0, "F0": 3.0, "F1": 2.0, "sigma": 0.1}
    z = space.to_unconstrained(nat)
    assert np.all(np.isfinite(z))
    back = space.to_natural(z)
    eps = space.margin
    assert 0 < back["rho_s"] <= 1.01 * eps
    assert 0 < back["p"] - 0.0 <= 1.01 * eps * 4.0
    assert 1.0 - (back["F0"] - back["F1"]) == pytest.approx(eps, rel=1e-3)
    assert back["alpha"] > 1e-6 and back["alpha"] == pytest.approx(1e-6, rel=1e-6)


@pytest.mark.parametrize("model,kind", [("sgd", "gaussian_cbrt"), ("beckmann", "student_t_cbrt")])
def test_casadi_matches_numpy(model, kind):
    space = parameter_space(model, kind)
    z = np.random.default_rng(3).normal(0.0, 1.5, space.ndim)
    zs = ca.MX.sym("z", space.ndim)
    nat = space.to_natural(zs, xp=CASADI)
    fn = ca.Function("f", [zs], [ca.vertcat(*[nat[n] for n in space.names]),
                                 space.log_jacobian(zs, xp=CASADI)])
    vals, lj = fn(z)
    ref = space.to_natural(z)
    np.testing.assert_allclose(np.asarray(vals).ravel(), [ref[n] for n in space.names],
                               rtol=1e-12)
    assert float(lj) == pytest.approx(float(space.log_jacobian(z)), rel=1e-12)


def _fd_jacobian(space, z, h=1e-6):
    d = space.ndim
    jac = np.zeros((d, d))
    for j in range(d):
        e = np.zeros(d)
        e[j] = h
        up, dn = space.to_natural(z + e), space.to_natural(z - e)
        jac[:, j] = [(up[n] - dn[n]) / (2 * h) for n in space.names]
    return jac


@pytest.mark.parametrize("model,kind", SPACES)
def test_jacobian_and_log_det_vs_finite_differences(model, kind):
    space = parameter_space(model, kind)
    rng = np.random.default_rng(4)
    for _ in range(3):
        z = rng.normal(0.0, 1.0, space.ndim)
        fd = _fd_jacobian(space, z)
        np.testing.assert_allclose(space.dnatural_dz(z), fd, rtol=1e-6, atol=1e-9)
        sign, logdet = np.linalg.slogdet(fd)
        assert sign > 0
        assert float(space.log_jacobian(z)) == pytest.approx(logdet, abs=1e-6)


def test_batched_shapes():
    space = parameter_space("ggx", "gaussian_cbrt")
    z = np.zeros((4, 3, space.ndim))
    nat = space.to_natural(z)
    assert all(v.shape == (4, 3) for v in nat.values())
    assert space.log_jacobian(z).shape == (4, 3)


def test_box_coordinates_and_linear_constraint():
    space = parameter_space("sgd", "gaussian_cbrt")
    lo, hi = space.box_bounds()
    i = space.names.index("alpha")
    assert lo[i] == pytest.approx(math.log(1e-6)) and hi[i] == pytest.approx(math.log(2.0))
    row, ub = space.linear_constraint()
    assert ub == 1.0 and row[space.names.index("F0")] == 1 and row[space.names.index("F1")] == -1
    nat = {"rho_d": 0.1, "rho_s": 0.2, "alpha": 0.01, "p": 0.5, "F0": 0.3, "F1": 0.1, "sigma": 0.2}
    back = space.box_to_natural(space.to_box(nat))
    for n in space.names:
        assert back[n] == pytest.approx(nat[n], rel=1e-14)


def test_bounds_override_and_errors():
    space = parameter_space("beckmann", bounds={"m": (1e-3, 1.0), "F0_minus_F1_max": None})
    assert space.bounds["m"] == (1e-3, 1.0) and space.linear_constraint() is None
    with pytest.raises(ValueError, match="unknown model"):
        parameter_space("phong")
    with pytest.raises(ValueError, match="unknown bound"):
        parameter_space("sgd", bounds={"beta": (0, 1)})
    with pytest.raises(ValueError, match="F1 box must be implied"):
        parameter_space("sgd", bounds={"F1": (-0.5, math.inf)})
    with pytest.raises(ValueError, match="empty interval"):
        parameter_space("sgd", bounds={"p": (1.0, 1.0)})
