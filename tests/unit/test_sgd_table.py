"""Tests of the smooth SGD G1 table (sgdstat.models.sgd_table).

Independent routes: the exact quadrature :func:`sgdstat.models.sgd.sgd_G1`, the Beckmann
closed form (SGD with ``p = 0`` is Beckmann with ``m**2 = alpha``), SciPy's ``NdBSpline``
on the same knots and coefficients, and finite differences for CasADi derivatives.
"""

import importlib.util
import math
import pickle
import threading

import casadi as ca
import numpy as np
import pytest
from scipy.interpolate import NdBSpline

from sgdstat.backend import CASADI
from sgdstat.models import sgd_table as st
from sgdstat.models import sgd_table_cache as tc
from sgdstat.models.beckmann import beckmann_G1

HAVE_SGD = importlib.util.find_spec("sgdstat.models.sgd") is not None
needs_sgd = pytest.mark.skipif(not HAVE_SGD, reason="sgdstat.models.sgd (exact G1) not written yet")

HALF_PI = 0.5 * math.pi
#: Accuracy promised on alpha in [1e-5, 2], p in [0, 3] and on the fitter box
#: alpha in [1e-6, 2], p in [0, 4] (measured maxima on 1e5 points: 1.7e-6 and 5.6e-6).
TOL = 1e-5


def beckmann_family(theta, alpha, p):
    """Closed-form oracle: Beckmann G1 with ``m**2 = alpha (1 + p/4)``.

    At ``p = 0`` it is the SGD G1 exactly (SGD with ``p = 0`` is Beckmann, ``m**2 = alpha``);
    the ``p`` dependence only exercises the table's third axis.
    """
    return beckmann_G1(theta, np.sqrt(alpha * (1.0 + 0.25 * np.asarray(p))))


#: Small spec for machinery tests with the closed-form oracle.
SMALL = st.TableSpec(
    u=st.Axis((-21.0, 2.5), (150,)),
    log_alpha=st.Axis((math.log(1e-6), math.log(2.0)), (60,)),
    p=st.Axis((0.0, 4.0), (10,)),
)
#: Tiny spec for cache tests.
TINY = st.TableSpec(
    u=st.Axis((-12.0, 2.5), (20,)),
    log_alpha=st.Axis((math.log(1e-3), math.log(2.0)), (6,)),
    p=st.Axis((0.0, 4.0), (4,)),
)


@pytest.fixture(scope="module")
def table():
    if not HAVE_SGD:
        pytest.skip("sgdstat.models.sgd (exact G1) not written yet")
    return tc.get_table()


@pytest.fixture(scope="module")
def beck_table():
    return st.build_table(SMALL, beckmann_family)


def random_points(rng, n, alpha_min, p_max, *, u_range=None):
    """(theta, alpha, p): theta uniform on [0, pi/2) or log-cot uniform on u_range."""
    if u_range is None:
        theta = rng.uniform(0.0, HALF_PI, n)
    else:
        theta = np.arctan(np.exp(-rng.uniform(*u_range, n)))
    alpha = np.exp(rng.uniform(math.log(alpha_min), math.log(2.0), n))
    return theta, alpha, rng.uniform(0.0, p_max, n)


# ------------------------------------------------------------------- accuracy
@needs_sgd
@pytest.mark.parametrize(
    ("alpha_min", "p_max", "u_range"),
    [
        (1e-5, 3.0, None),  # the contract: uniform theta
        (1e-5, 3.0, (-30.0, 3.0)),  # near-horizon angles, where small alpha varies
        (1e-6, 4.0, None),  # the fitter's box
        (1e-6, 4.0, (-30.0, 3.0)),
    ],
)
def test_accuracy_against_exact_quadrature(table, alpha_min, p_max, u_range):
    from sgdstat.models.sgd import sgd_G1

    rng = np.random.default_rng(20120612)
    theta, alpha, p = random_points(rng, 10_000, alpha_min, p_max, u_range=u_range)
    err = np.abs(table.g1(theta, alpha, p) - sgd_G1(theta, alpha, p))
    assert err.max() <= TOL


def test_p0_matches_beckmann_closed_form(table):
    rng = np.random.default_rng(7)
    for u_range in (None, (-30.0, 3.0)):
        theta, alpha, _ = random_points(rng, 5_000, 1e-5, 0.0, u_range=u_range)
        err = np.abs(table.g1(theta, alpha, 0.0) - beckmann_G1(theta, np.sqrt(alpha)))
        assert err.max() <= TOL


def test_machinery_on_beckmann_oracle(beck_table):
    """Spline, low-end continuation and top end, built from the closed form only."""
    rng = np.random.default_rng(3)
    for u_range in (None, (-40.0, 4.0), (-60.0, -21.0)):
        theta, alpha, p = random_points(rng, 5_000, 1e-6, 4.0, u_range=u_range)
        err = np.abs(beck_table.g1(theta, alpha, p) - beckmann_family(theta, alpha, p))
        assert err.max() <= TOL


def test_matches_scipy_ndbspline(table):
    spline = NdBSpline(table.knots, table.coef, 3)
    rng = np.random.default_rng(5)
    theta, alpha, p = random_points(rng, 4_000, 1e-6, 4.0, u_range=(table.u_min, table.u_max))
    u = np.log(1 / np.tan(theta))
    ref = spline(np.column_stack([u, np.log(alpha), p]))
    np.testing.assert_allclose(table.g1(theta, alpha, p), ref, rtol=0, atol=1e-13)
    fixed = np.column_stack([u, np.full_like(u, np.log(0.37)), np.full_like(u, 1.7)])
    np.testing.assert_allclose(table.g1(theta, 0.37, 1.7), spline(fixed), rtol=0, atol=1e-13)


# ------------------------------------------------------------ special values
def test_ends_of_theta(beck_table):
    theta = np.array([-1.0, -0.0, 0.0, 1e-300, HALF_PI, 2.0, 4.0, np.inf])
    g = beck_table.g1(theta, 0.1, 0.5)
    np.testing.assert_array_equal(g, [1, 1, 1, 1, 0, 0, 0, 0])
    assert np.isnan(beck_table.g1(np.nan, 0.1, 0.5))
    near = HALF_PI - np.logspace(-300, -1, 200)
    g = beck_table.g1(near, 1e-6, 0.0)
    assert np.all(np.isfinite(g)) and np.all(g >= 0) and np.all(np.diff(g) >= 0)


def test_continuous_across_table_ends(beck_table):
    for u_edge in (beck_table.u_min, beck_table.u_max):
        theta = np.arctan(np.exp(-(u_edge + np.array([-1e-9, 0.0, 1e-9]))))
        g = beck_table.g1(theta, 1e-3, 1.0)
        assert np.ptp(g) < 1e-8


def test_parameters_clipped_never_nan(beck_table):
    theta = np.linspace(0, HALF_PI, 50)
    t = beck_table
    np.testing.assert_allclose(
        t.g1(theta, 10.0, 9.0), t.g1(theta, t.alpha_max, t.p_max), atol=1e-15
    )
    np.testing.assert_allclose(t.g1(theta, 1e-12, -3.0), t.g1(theta, t.alpha_min, 0.0), atol=1e-15)
    for a, p in [(0.0, 1.0), (-1.0, 1.0), (np.inf, np.inf), (1e-320, -np.inf)]:
        assert np.all(np.isfinite(t.g1(theta, a, p)))
    g = t.g1(theta[1:4], [0.1, np.nan, 0.1], [0.5, 0.5, np.nan])
    assert np.isfinite(g[0]) and np.all(np.isnan(g[1:]))


# --------------------------------------------------------------- broadcasting
def test_batched_walkers_equal_loop(beck_table):
    rng = np.random.default_rng(11)
    theta = rng.uniform(0, HALF_PI, 5_000)
    alpha = np.exp(rng.uniform(-12, 0.5, (32, 1)))
    p = rng.uniform(0, 4, (32, 1))
    g = beck_table.g1(theta, alpha, p)
    assert g.shape == (32, 5_000)
    loop = np.array([beck_table.g1(theta, a, q) for a, q in zip(alpha[:, 0], p[:, 0], strict=True)])
    np.testing.assert_array_equal(g, loop)


def test_general_broadcasting_equals_pointwise(beck_table):
    rng = np.random.default_rng(12)
    theta = rng.uniform(0, HALF_PI, (3, 1, 4))
    alpha = np.exp(rng.uniform(-12, 0.5, (5, 1)))
    p = rng.uniform(0, 4, (1, 4))
    g = beck_table.g1(theta, alpha, p)
    assert g.shape == (3, 5, 4)
    t, a, q = np.broadcast_arrays(theta, alpha, p)
    ref = np.array(
        [beck_table.g1(x, y, z) for x, y, z in zip(t.ravel(), a.ravel(), q.ravel(), strict=True)]
    )
    np.testing.assert_allclose(g.ravel(), ref, rtol=0, atol=1e-15)
    m = 1_000
    th, al, pp = rng.uniform(0, HALF_PI, m), np.exp(rng.uniform(-12, 0.5, m)), rng.uniform(0, 4, m)
    g = beck_table.g1(th, al, pp)
    assert g.shape == (m,)
    ref = np.array([beck_table.g1(x, y, z) for x, y, z in zip(th, al, pp, strict=True)])
    np.testing.assert_allclose(g, ref, rtol=0, atol=1e-15)
    assert np.shape(beck_table.g1(0.3, 0.1, 0.2)) == ()


def test_design_and_coefficients_fast_path(beck_table):
    rng = np.random.default_rng(13)
    theta = rng.uniform(-0.1, 1.7, 2_000)
    b = beck_table.design(theta)
    assert b.shape == (2_000, beck_table.n_u) and b.nnz == 4 * 2_000
    c = beck_table.coefficients(np.array([[0.01], [0.2]]), np.array([[0.5], [2.0]]))
    assert c.shape == (beck_table.n_u, 2, 1)
    np.testing.assert_allclose(b @ c[:, 0, 0], beck_table.g1(theta, 0.01, 0.5), rtol=0, atol=1e-15)
    assert beck_table.design(theta.copy()) is b  # cached by content, not by id
    assert beck_table.design(theta + 1e-3) is not b
    with pytest.raises(ValueError):
        b.data[0] = 2.0
    start, w = beck_table.design_rows(theta)  # the same rows as arrays
    c0 = c[:, 0, 0]
    gathered = np.einsum("ik,ik->i", w, c0[start[:, None] + np.arange(4)])
    np.testing.assert_allclose(gathered, beck_table.g1(theta, 0.01, 0.5), rtol=0, atol=1e-15)
    np.testing.assert_array_equal(b.indices.reshape(-1, 4), start[:, None] + np.arange(4))


# ------------------------------------------------------------------- CasADi
@pytest.mark.parametrize("sym", [ca.SX, ca.MX])
def test_casadi_equals_numpy(beck_table, sym):
    rng = np.random.default_rng(14)
    theta = np.concatenate([rng.uniform(0, HALF_PI, 500), [0.0, -0.2, HALF_PI, 1.6]])
    a, q = sym.sym("alpha"), sym.sym("p")
    expr = beck_table.g1(theta, a, q, xp=CASADI)
    assert expr.shape == (theta.size, 1)
    f = ca.Function("g1", [a, q], [expr])
    for alpha, p in [(1e-6, 0.0), (3e-4, 1.3), (0.05, 2.71), (2.0, 4.0), (7.0, -1.0)]:
        got = np.asarray(f(alpha, p)).ravel()
        np.testing.assert_allclose(got, beck_table.g1(theta, alpha, p), rtol=1e-12, atol=1e-15)
    column = beck_table.g1(ca.DM(theta[:10]), 0.1, 0.3, xp=CASADI)
    np.testing.assert_allclose(
        np.asarray(column).ravel(), beck_table.g1(theta[:10], 0.1, 0.3), rtol=1e-12
    )


def test_casadi_equals_numpy_default_table(table):
    rng = np.random.default_rng(15)
    theta = rng.uniform(0, HALF_PI, 1_000)
    a, q = ca.MX.sym("alpha"), ca.MX.sym("p")
    f = ca.Function("g1", [a, q], [table.g1(theta, a, q, xp=CASADI)])
    for alpha, p in [(2e-6, 0.2), (1e-3, 1.31), (0.4, 3.3)]:
        np.testing.assert_allclose(
            np.asarray(f(alpha, p)).ravel(), table.g1(theta, alpha, p), rtol=1e-12, atol=1e-15
        )


def _jac_hess(tab, theta, sym):
    a, q = sym.sym("alpha"), sym.sym("p")
    x = ca.vertcat(a, q)
    g = tab.g1(theta, a, q, xp=CASADI)
    return ca.Function("jh", [a, q], [ca.jacobian(g, x), ca.hessian(ca.sum1(g), x)[0]])


@pytest.mark.parametrize("sym", [ca.SX, ca.MX])
def test_casadi_gradient_and_hessian_match_finite_differences(table, sym):
    """AD Jacobian of G1 vs central differences of the NumPy path (steps 1e-6: truncation
    and rounding both ~1e-10 relative), and the AD Hessian of sum(G1) vs central
    differences of the AD gradient (steps 1e-5; the points avoid knots, where the third
    derivative of the cubic spline jumps)."""
    theta = np.arctan(np.exp(-np.linspace(-14.0, 2.0, 300)))
    jh = _jac_hess(table, theta, sym)

    def grad(al, pp):
        return np.asarray(jh(al, pp)[0]).sum(axis=0)

    for alpha, p in [(3.3e-5, 0.437), (2.2e-3, 1.234), (0.31, 2.517)]:  # off the knots
        jac, hess = (np.asarray(v) for v in jh(alpha, p))
        ha, hp = 1e-6 * alpha, 1e-6
        fd_a = (table.g1(theta, alpha + ha, p) - table.g1(theta, alpha - ha, p)) / (2 * ha)
        fd_p = (table.g1(theta, alpha, p + hp) - table.g1(theta, alpha, p - hp)) / (2 * hp)
        np.testing.assert_allclose(jac[:, 0], fd_a, rtol=0, atol=1e-7 * np.abs(fd_a).max())
        np.testing.assert_allclose(jac[:, 1], fd_p, rtol=0, atol=1e-7 * np.abs(fd_p).max())
        fd_h = np.column_stack(
            [
                (grad(alpha + 10 * ha, p) - grad(alpha - 10 * ha, p)) / (20 * ha),
                (grad(alpha, p + 10 * hp) - grad(alpha, p - 10 * hp)) / (20 * hp),
            ]
        )
        np.testing.assert_allclose(hess, fd_h, rtol=1e-6, atol=0)
        np.testing.assert_allclose(hess, hess.T, rtol=1e-12)


def test_gradient_at_parameter_bounds_is_one_sided(beck_table):
    """At p = 0 and alpha = alpha_max the derivative is the inside one, not halved."""
    t = beck_table
    theta = np.array([0.9, 1.3, 1.5])
    jac = np.asarray(_jac_hess(t, theta, ca.MX)(t.alpha_max, 0.0)[0])
    h = 1e-7
    inside_a = (t.g1(theta, t.alpha_max, 0.0) - t.g1(theta, t.alpha_max * (1 - h), 0.0)) / (
        h * t.alpha_max
    )
    inside_p = (t.g1(theta, t.alpha_max, h) - t.g1(theta, t.alpha_max, 0.0)) / h
    for ad, fd in ((jac[:, 0], inside_a), (jac[:, 1], inside_p)):
        assert np.all(np.abs(fd) > 1e-3)
        np.testing.assert_allclose(ad, fd, rtol=1e-5)
    jac = np.asarray(_jac_hess(t, theta, ca.MX)(10.0, -1.0)[0])
    np.testing.assert_array_equal(jac, 0.0)  # clipped from outside: flat


def test_pickle_round_trip(beck_table):
    """Tables travel to multiprocessing workers (e.g. an emcee pool)."""
    theta = np.linspace(0.0, HALF_PI, 9)
    beck_table.design(theta)  # fill the caches, which are not pickled
    beck_table.coefficients(ca.MX.sym("a"), 0.5, xp=CASADI)
    copy = pickle.loads(pickle.dumps(beck_table))
    assert copy.key == beck_table.key
    np.testing.assert_array_equal(copy.g1(theta, 0.1, 0.5), beck_table.g1(theta, 0.1, 0.5))


def test_symbolic_theta_rejected(beck_table):
    with pytest.raises(TypeError):
        beck_table.g1(ca.SX.sym("t"), 0.1, 0.2, xp=CASADI)


# -------------------------------------------------------------------- cache
class _Counting:
    """Beckmann oracle that counts the builds it serves."""

    def __init__(self):
        self.calls = 0
        self.lock = threading.Lock()

    def __call__(self, theta, alpha, p):
        with self.lock:
            self.calls += 1
        return beckmann_family(theta, alpha, p)


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("SGDSTAT_CACHE_DIR", str(tmp_path))
    return tmp_path


def _n_builds(counter):
    """Exact calls per build of TINY: one per log-alpha site."""
    return counter.calls // TINY.log_alpha.sites().size


def test_cache_reuses_good_file(cache):
    exact = _Counting()
    first = tc.load_or_build(TINY, exact)
    files = sorted(cache.glob("*.npz"))
    assert len(files) == 1 and _n_builds(exact) == 1
    again = tc.load_or_build(TINY, exact)
    assert _n_builds(exact) == 1
    np.testing.assert_array_equal(again.coef, first.coef)
    assert again.key == first.key
    assert not list(cache.glob("*.tmp"))


def test_cache_rebuilds_on_version_mismatch(cache, monkeypatch):
    exact = _Counting()
    tc.load_or_build(TINY, exact)
    (path,) = cache.glob("*.npz")
    with np.load(path) as f:
        data = dict(f)
    data["key"] = np.array(str(data["key"]).replace('"format": 1', '"format": 0'))
    np.savez(path, **data)
    tc.load_or_build(TINY, exact)
    assert _n_builds(exact) == 2
    with np.load(path) as f:
        assert '"format": 1' in str(f["key"])
    # a different build parameter is a different key (and file)
    other = st.TableSpec(u=TINY.u, log_alpha=TINY.log_alpha, p=st.Axis((0.0, 4.0), (5,)))
    tc.load_or_build(other, exact)
    assert len(list(cache.glob("*.npz"))) == 2
    # so is a new table format version
    monkeypatch.setattr(st, "TABLE_FORMAT_VERSION", 99)
    tc.load_or_build(TINY, exact)
    assert len(list(cache.glob("*.npz"))) == 3
    assert _n_builds(exact) == 4


def test_cache_rebuilds_in_place_when_exact_source_changes(cache, monkeypatch):
    exact = _Counting()
    tc.load_or_build(TINY, exact)
    real = st._exact_identity
    monkeypatch.setattr(st, "_exact_identity", lambda f: {**real(f), "sha256": "edited"})
    tc.load_or_build(TINY, exact)
    assert _n_builds(exact) == 2
    (path,) = cache.glob("*.npz")  # same file, new key
    with np.load(path) as f:
        assert '"edited"' in str(f["key"])


@pytest.mark.parametrize("damage", ["garbage", "truncated", "nan"])
def test_cache_rebuilds_corrupt_file(cache, damage):
    exact = _Counting()
    good = tc.load_or_build(TINY, exact)
    (path,) = cache.glob("*.npz")
    if damage == "garbage":
        path.write_bytes(b"not a table")
    elif damage == "truncated":
        path.write_bytes(path.read_bytes()[:200])
    else:
        with np.load(path) as f:
            data = dict(f)
        data["coef"] = np.where(data["coef"] == 1.0, 1.0, np.nan)
        np.savez(path, **data)
    rebuilt = tc.load_or_build(TINY, exact)
    assert _n_builds(exact) == 2
    np.testing.assert_array_equal(rebuilt.coef, good.coef)
    assert tc._load(path, good.key) is not None


def test_concurrent_builders_build_once(cache):
    exact = _Counting()
    out = []
    threads = [
        threading.Thread(target=lambda: out.append(tc.load_or_build(TINY, exact))) for _ in range(3)
    ]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert len(out) == 3 and _n_builds(exact) == 1
    assert not list(cache.glob("*.tmp"))


def test_unwritable_cache_still_returns_table(tmp_path, monkeypatch):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    monkeypatch.setenv("SGDSTAT_CACHE_DIR", str(blocker / "cache"))
    with pytest.warns(UserWarning, match="not cached"):
        table = tc.load_or_build(TINY, beckmann_family)
    np.testing.assert_array_equal(table.coef, st.build_table(TINY, beckmann_family).coef)


def test_build_rejects_low_u_max():
    spec = st.TableSpec(u=st.Axis((-5.0, 0.0), (10,)), log_alpha=TINY.log_alpha, p=TINY.p)
    with pytest.raises(ValueError, match="differs from 1"):
        st.build_table(spec, beckmann_family)


def test_axis_validation():
    with pytest.raises(ValueError):
        st.Axis((0.0, 1.0), (2, 3)).sites()
    np.testing.assert_allclose(
        st.Axis((0.0, 1.0, 3.0), (2, 4)).sites(), [0, 0.5, 1, 1.5, 2, 2.5, 3]
    )


def test_default_table_shared_and_wrapped(table):
    assert tc.get_table() is table
    theta = np.linspace(0, HALF_PI, 7)
    np.testing.assert_array_equal(tc.sgd_G1_smooth(theta, 0.1, 0.5), table.g1(theta, 0.1, 0.5))
