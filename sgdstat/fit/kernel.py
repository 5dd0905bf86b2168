"""Compiled fit objective: value, gradient and exact Hessian summed by one C loop.

The fit objective of :class:`~sgdstat.fit.likelihood.Likelihood` is a sum over samples,
``S(y) = sum_i (w_i / W) s(T(y_i) - T(f_i(theta(y))))`` (``s`` from
:func:`~sgdstat.fit.likelihood.sample_objective`, ``T`` from
:func:`~sgdstat.data.scales.transform`, ``f_i`` from
:func:`~sgdstat.models.cook_torrance.brdf`). This module traces that one formula with
CasADi SX symbols for a single sample and splits it three ways:

* **features**: sub-expressions of the angles only (``casadi.extract_parametric``),
  computed once per data set;
* **parameter-only quantities** ``q(theta)`` (the SGD normalisation ``K``, powers of
  ``alpha``), computed once per evaluation;
* the **per-sample remainder** ``e(z)`` of ``z = (theta, q)``, whose gradient and Hessian
  in ``z`` CasADi differentiates (SX).

One C loop, emitted from the SX instructions by :mod:`sgdstat.fit.simd` and vectorised
over the samples by the compiler, sums ``e``, ``grad_z e`` and the upper triangle of
``hess_z e`` in one pass (IPOPT asks for all three at nearly every point it visits, and
one pass costs less than separate value, gradient and Hessian sweeps); sub-expressions
of the parameters alone are computed once per evaluation, outside the loop. The chain
rule through ``z(y) = (theta(y), q(theta(y)))`` (box coordinates ``y`` of
:class:`~sgdstat.fit.transforms.ParameterSpace`) is applied once per evaluation:
``grad_y S = J^T g`` and ``hess_y S = J^T H J + sum_k g_k hess_y z_k``. Derivatives are
exact (AD), the cost per evaluation is linear in the number of samples, and no
expression over the data is built.

The SGD masking term is the table :mod:`sgdstat.models.sgd_table`,
``G1_k = b_k . c(alpha, p)[rows_k]`` (4 design weights per sample): the traced formula
gets a placeholder per G1 factor; the loop gathers ``c`` and its first and second
derivatives in ``(alpha, p)`` at the sample's rows, and the kernel chains them exactly.
The design rows are those of the NumPy model's ``theta_i, theta_o``
(:meth:`Likelihood.geometry`), checked against the traced G1 arguments on a few samples,
so the table's content-keyed design cache serves the NumPy and the compiled route.

The feature map and the objective loop are built with the tiers of
:func:`sgdstat.fit.simd.build` and cached under ``<cache_dir>/kernels/``
(:mod:`sgdstat.fit.cbuild`) by a digest of their source and flags, so each is built once
per machine and model/likelihood kind. :class:`KernelUnavailable` is raised when no
compiler works; callers then fall back to the symbolic CasADi objective
(``engine="symbolic"`` in :mod:`sgdstat.fit.ipopt`).
"""

from __future__ import annotations

import ctypes
import hashlib
import threading
from collections import OrderedDict

import casadi as ca
import numpy as np

from sgdstat.backend import CASADI
from sgdstat.data.scales import transform
from sgdstat.fit import simd
from sgdstat.fit.cbuild import KernelUnavailable, compiler
from sgdstat.fit.likelihood import sample_objective
from sgdstat.models.cook_torrance import brdf
from sgdstat.models.distributions import Distribution
from sgdstat.models.registry import get_model

__all__ = [
    "TABLE_NNZ",
    "DeferredG1",
    "KernelUnavailable",
    "CompiledObjective",
    "compiler",
]

TABLE_NNZ = 4
"""Non-zeros per design row of the cubic B-spline G1 table."""

_ORDERS = 6  # gathered per G1 factor: c, dc/dalpha, dc/dp, d2c/dalpha2, d2c/dalpha dp, d2c/dp2


class DeferredG1(Distribution):
    """A distribution whose G1 returns a fresh SX symbol and records the angle it was asked for.

    Traces a formula whose G1 needs numeric angles (the SGD table): ``calls`` holds
    ``(theta expression, placeholder)`` pairs in call order.
    """

    def __init__(self, base: Distribution):
        self.base = base
        self.name, self.lobe_names = base.name, base.lobe_names
        self.roughness_name = base.roughness_name
        self.calls: list[tuple[ca.SX, ca.SX]] = []

    def _D(self, theta_m, *lobe, xp):
        return self.base._D(theta_m, *lobe, xp=xp)

    def _G1(self, theta, *lobe, xp):
        g = ca.SX.sym(f"g1_{len(self.calls)}")
        self.calls.append((theta, g))
        return g


# ------------------------------------------------------------------------- trace
_CHEAP_OPS = 3
"""Parameter-only quantities of at most this many operations (``1 - F1``, ``rho_d / pi``)
are recomputed per sample instead of becoming Hessian coordinates."""


def _total_derivatives(e, z, u, du, d2u):
    """Gradient and Hessian in ``z`` of ``e(z, u(z))``.

    ``u`` (m symbols) stand for inner functions with Jacobian ``du`` (m x nz) and
    Hessians ``d2u`` (m matrices nz x nz); returns SX ``(grad, hess)``.
    """
    e_z, e_u = ca.gradient(e, z), ca.gradient(e, u)
    h_zu = ca.jacobian(e_z, u)
    grad = e_z + ca.mtimes(du.T, e_u)
    hess = (ca.hessian(e, z)[0] + ca.mtimes(h_zu, du) + ca.mtimes(du.T, h_zu.T)
            + ca.mtimes(du.T, ca.mtimes(ca.jacobian(e_u, u), du)))
    for k, h in enumerate(d2u):
        hess = hess + e_u[k] * h
    return grad, hess


class _Trace:
    """The split formula of one parameter space (see the module docstring).

    Attributes: ``feat`` (angles (3) -> features), ``g1_args`` (angles -> the traced G1
    arguments, for the check of the design angles), ``kernel``
    (per-sample inputs ``feat``, ``data`` = (T(y), w/W, cos theta_i), per G1 factor ``b_k``
    (4) and the gathered ``C_k`` (4 x 6); shared ``z``; output ``e``, ``grad_z e`` and the
    non-zeros of the upper triangle of ``hess_z e``), ``value`` (``e`` alone, from the
    gathered values ``c_k`` (4) of the table coefficients), ``to_z`` (``theta -> z``),
    ``chain`` (``y -> z, dz/dy``), ``chain_h`` (``y, g -> sum_k g_k hess_y z_k``),
    ``hess_sp`` (sparsity of the summed upper triangle), sizes ``nf``, ``ng``, ``nz``.

    The sample's objective is differentiated as ``E(theta, rho)`` composed with the BRDF
    ``rho(z, G1)`` composed with the table ``G1(alpha, p)`` (:func:`_total_derivatives`
    at each level), which keeps the transform and noise model out of the Hessian sweep.
    """

    def __init__(self, space):
        names = space.names
        theta = ca.SX.sym("theta", len(names))
        nat = {n: theta[j] for j, n in enumerate(names)}
        ang = ca.SX.sym("ang", 3)
        data = ca.SX.sym("data", 3)
        spec = get_model(space.model)
        dist = spec.distribution
        traced = DeferredG1(dist) if spec.g1_table else dist
        rho = brdf(traced, {n: nat[n] for n in space.model_names}, ang[0], ang[1], ang[2],
                   xp=CASADI)
        calls = getattr(traced, "calls", [])
        rho, fsyms, fexprs = ca.extract_parametric(rho, ang)
        self.nf = len(fsyms)
        self.ng = len(calls)
        self.feat = ca.Function("feat", [ang], [ca.vertcat(*fexprs)])
        self.g1_args = ca.Function("g1_args", [ang], [ca.vertcat(*(t for t, _ in calls))])
        feat = ca.vertcat(*fsyms) if fsyms else ca.SX(0, 1)
        rho_sym = ca.SX.sym("rho")
        r = data[0] - transform(space.kind, rho_sym, data[2], CASADI)
        e = data[1] * sample_objective(space.kind, r, nat, CASADI)
        (rho, e), qsyms, qexprs = ca.extract_parametric([rho, e], theta)
        kept = []
        for sym, expr in zip(qsyms, qexprs, strict=True):
            if ca.Function("q", [theta], [expr]).n_instructions() - 2 <= _CHEAP_OPS:
                rho, e = ca.substitute([rho, e], [sym], [expr])
            else:
                kept.append((sym, expr))
        z = ca.vertcat(theta, *(s for s, _ in kept))
        self.nz = nz = z.numel()

        g = ca.vertcat(*(s for _, s in calls)) if calls else ca.SX(0, 1)
        b = [ca.SX.sym(f"b{k}", TABLE_NNZ) for k in range(self.ng)]
        cg = [ca.SX.sym(f"c{k}", TABLE_NNZ, _ORDERS) for k in range(self.ng)]
        dg, d2g = ca.SX(self.ng, nz), []
        if calls:
            ia, ip = names.index("alpha"), names.index("p")
            for k in range(self.ng):
                dg[k, ia] = ca.dot(b[k], cg[k][:, 1])
                dg[k, ip] = ca.dot(b[k], cg[k][:, 2])
                d2 = ca.SX(nz, nz)
                d2[ia, ia] = ca.dot(b[k], cg[k][:, 3])
                d2[ia, ip] = d2[ip, ia] = ca.dot(b[k], cg[k][:, 4])
                d2[ip, ip] = ca.dot(b[k], cg[k][:, 5])
                d2g.append(d2)
        rho_grad, rho_hess = _total_derivatives(rho, z, g, dg, d2g)

        grad, hess = _total_derivatives(e, z, rho_sym, rho_grad.T, [rho_hess])
        upper = ca.triu(ca.sparsify(ca.densify(hess)))
        self.hess_sp = upper.sparsity()
        hess_nz = ca.vertcat(*upper.nonzeros()) if upper.nnz() else ca.SX(0, 1)
        out = ca.substitute(ca.vertcat(e, grad, hess_nz), rho_sym, rho)
        if calls:
            g_val = ca.vertcat(*(ca.dot(b[k], cg[k][:, 0]) for k in range(self.ng)))
            out = ca.substitute(out, g, g_val)
        ins = [feat, data, *(v for k in range(self.ng) for v in (b[k], cg[k])), z]
        self.kernel = ca.Function("sgdstat_sample", ins, [out])
        value = ca.substitute(e, rho_sym, rho)
        c0 = [ca.SX.sym(f"v{k}", TABLE_NNZ) for k in range(self.ng)]
        if calls:
            value = ca.substitute(value, g, ca.vertcat(*(ca.dot(b[k], c0[k])
                                                         for k in range(self.ng))))
        ins = [feat, data, *(v for k in range(self.ng) for v in (b[k], c0[k])), z]
        self.value = ca.Function("sgdstat_value", ins, [value])
        self.to_z = ca.Function("to_z", [theta], [ca.vertcat(theta, *(e for _, e in kept))])

        y = ca.SX.sym("y", len(names))
        box = space.box_to_natural(y, xp=CASADI)
        theta_y = ca.vertcat(*(box[n] for n in names))
        q_y = ca.vertcat(*(e for _, e in kept)) if kept else ca.SX(0, 1)
        z_y = ca.vertcat(theta_y, ca.substitute(q_y, theta, theta_y))
        lam = ca.SX.sym("lam", nz)
        self.chain = ca.Function("chain", [y], [z_y, ca.jacobian(z_y, y)])
        self.chain_h = ca.Function("chain_h", [y, lam], [ca.hessian(ca.dot(lam, z_y), y)[0]])


def _features_source(trace, vector_math) -> str:
    """C source of ``sgdstat_features``: ``trace.feat`` (the angle features) at every
    sample, vectorised over samples (:mod:`sgdstat.fit.simd`); angles ``angT`` (3 x n) and
    the output ``outT`` (nnz_out x n) are sample-major. The rows of ``outT`` never
    overlap, which ``GCC ivdep`` tells the compiler (it cannot prove it for an unknown
    ``n`` and gives up vectorising with a dozen rows to check)."""
    code = simd.emit(trace.feat, None, lambda i_in, nz: f"a{nz}[i]", prefix="f")
    rows = [f"const double* restrict a{k} = angT + {k} * n;" for k in range(3)]
    rows += [f"double* restrict o{m} = outT + {m} * n;" for m in range(len(code.outputs))]
    stores = [f"o{m}[i] = {o};" for m, o in enumerate(code.outputs)]
    return simd.map_source(
        "sgdstat_features(long long int n, const double* restrict angT, double* restrict outT)",
        code, vector_math, rows, stores)


class _Kernels:
    """The trace of one parameter space and its compiled feature map."""

    def __init__(self, space):
        self.key = (space.model, space.kind, tuple(space.names))
        self.trace = tr = _Trace(space)
        self.features = simd.build_once("features", space,
                                        lambda fns: _features_source(tr, fns))

    def feature_rows(self, angles: np.ndarray) -> np.ndarray:
        """Features of ``angles`` (3 x n, ``n`` a multiple of ``LANES``), shape (nf, n)."""
        angles = np.ascontiguousarray(angles, dtype=float)
        out = np.empty((self.trace.feat.nnz_out(0), angles.shape[1]))
        ptr = ctypes.c_void_p
        self.features.lib.sgdstat_features(ctypes.c_longlong(angles.shape[1]),
                                           ptr(angles.ctypes.data), ptr(out.ctypes.data))
        return out


_KERNELS: dict = {}
_KERNELS_LOCK = threading.Lock()


def _kernels(space) -> _Kernels:
    key = (space.model, space.kind, space.names)
    with _KERNELS_LOCK:
        found = _KERNELS.get(key)
        if found is None:
            found = _KERNELS[key] = _Kernels(space)
        return found


def _objective_source(trace, vector_math) -> str:
    """C source of ``sgdstat_objective``: the sums over the samples of ``trace.kernel``'s
    output (``e``, ``grad_z e``, upper ``hess_z e``), vectorised over samples
    (:mod:`sgdstat.fit.simd`; ``vector_math``: math functions declared with a SIMD
    variant). Inputs are sample-major (``featT`` is ``nf x n``, ...), ``n`` a multiple of
    ``LANES``; each lane keeps its own partial sums, added in lane order at the end."""
    fun = trace.kernel
    last = fun.n_in() - 1

    def lane_ref(i_in, nz):
        if i_in == 0:
            return f"featT[{nz} * n + i]"
        if i_in == 1:
            return f"dataT[{nz} * n + i]"
        if i_in == last:
            return None
        k = (i_in - 2) // 2
        if i_in % 2 == 0:
            return f"bT[{k * TABLE_NNZ + nz} * n + i]"
        j, t = divmod(nz, TABLE_NNZ)  # the gathered (4 x 6) block is column-major
        return f"coef[{j} * n_u + rowsT[{k * TABLE_NNZ + t} * n + i]]"

    code = simd.emit(fun, lambda i_in, nz: f"z[{nz}]", lane_ref, cbrt=simd.cbrt_pays(vector_math))
    nout, lanes = len(code.outputs), simd.LANES
    pad = "\n      "
    sums = pad.join(f"acc[{m}][l] += {o};" for m, o in enumerate(code.outputs))
    return f"""{simd.PRELUDE}{simd.vector_declarations(code.calls, vector_math)}

int sgdstat_objective(long long int n, const double* restrict featT,
                      const double* restrict dataT, const double* restrict bT,
                      const int* restrict rowsT, const double* restrict coef,
                      long long int n_u, const double* restrict z, double* restrict out) {{
  SGDSTAT_FLUSH_BEGIN
  double acc[{nout}][{lanes}];
  long long int i0;
  int l, m;
  (void)bT; (void)rowsT; (void)coef; (void)n_u;
  {pad[:-4].join(code.invariant)}
  for (m = 0; m < {nout}; ++m)
    for (l = 0; l < {lanes}; ++l) acc[m][l] = 0.0;
  for (i0 = 0; i0 < n; i0 += {lanes}) {{
    for (l = 0; l < {lanes}; ++l) {{
      const long long int i = i0 + l;
      {pad.join(code.lane)}
      {sums}
    }}
  }}
  for (m = 0; m < {nout}; ++m) {{
    double s = 0.0;
    for (l = 0; l < {lanes}; ++l) s += acc[m][l];
    out[m] = s;
  }}
  SGDSTAT_FLUSH_END
  return 0;
}}
"""


_LAYOUT_CACHE = 3
"""Angle layouts (features and G1 design rows) kept by :class:`_Samples`: a fit job's
channels share the angles of its subsample, intermediate subsample and full data."""
_LAYOUTS: OrderedDict = OrderedDict()
_LAYOUTS_LOCK = threading.Lock()


def _padded_rows(n_pad: int, *columns) -> np.ndarray:
    """``(k, n_pad)`` array of the columns' dtype; the padding copies sample 0."""
    n = columns[0].size
    out = np.empty((len(columns), n_pad), dtype=np.result_type(*columns))
    for r, col in enumerate(columns):
        out[r, :n], out[r, n:] = col, col[0]
    return out


class _Samples:
    """A likelihood's samples laid out for the kernels: angle features, data columns
    ``(T(y), w / W, cos theta_i)``, G1 design rows and weights.

    ``sample_major=False``: arrays ``(n, k)`` (one sample's values together, for the
    walker-batched kernel); ``True``: ``(k, n_pad)`` with ``n_pad`` the next multiple of
    ``simd.LANES`` and zero-weight copies of the first sample as padding (for the
    sample-vectorised objective). The angle-only arrays (features, design rows and
    weights) are cached, read-only, by content of the angles (:data:`_LAYOUT_CACHE`).

    Raises
    ------
    KernelUnavailable
        No C compiler could build the kernels.
    """

    def __init__(self, likelihood, *, sample_major: bool = False):
        L = likelihood
        self.space = space = L.space
        self.kernels = _kernels(space)
        self.n = n = L.n
        self.total_weight = L.total_weight
        self.n_pad = n_pad = -(-n // simd.LANES) * simd.LANES
        data = _padded_rows(n_pad, L.target, L.weight / L.total_weight, L.cos_i)
        data[1, n:] = 0.0  # with weight 0
        self.data = self._layout(data, sample_major)
        for key, v in self._angle_layout(L, sample_major).items():
            setattr(self, key, v)
        if self.table is not None:
            self._ia, self._ip = space.names.index("alpha"), space.names.index("p")

    def _layout(self, rows: np.ndarray, sample_major: bool) -> np.ndarray:
        return np.ascontiguousarray(rows if sample_major else rows[:, :self.n].T)

    def _angle_layout(self, L, sample_major: bool) -> dict:
        """``feat``, ``rows``, ``b``, ``table``, ``n_u`` of the likelihood's angles."""
        angles = _padded_rows(self.n_pad, L.theta_h, L.theta_d, L.phi_d)
        key = (self.kernels.key, sample_major, self.n,
               hashlib.sha256(memoryview(angles).cast("B")).digest())
        with _LAYOUTS_LOCK:
            hit = _LAYOUTS.get(key)
            if hit is not None:
                _LAYOUTS.move_to_end(key)
                return hit
        tr = self.kernels.trace
        out = {"feat": self.kernels.feature_rows(angles)}
        if tr.ng:
            from sgdstat.models.sgd_table_cache import get_table

            out["table"] = table = get_table()
            out["n_u"] = table.n_u
            # the traced G1 calls are G1(theta_i), G1(theta_o) of the specular term; their
            # design rows come from the NumPy model's own angles, so the table's design
            # cache serves both routes
            n = self.n
            geo = L.geometry()
            g1_angles = [np.asarray(a, dtype=float).reshape(-1)
                         for a in (geo.theta_i, geo.theta_o)]
            probe = np.unique(np.linspace(0, n - 1, 16).astype(int))  # spread over the data
            traced = np.asarray(tr.g1_args.map(probe.size)(angles[:, probe]))
            if traced.shape[0] != len(g1_angles) or not np.allclose(
                    traced, [a[probe] for a in g1_angles], rtol=0.0, atol=1e-12):
                raise RuntimeError("the traced G1 arguments are not (theta_i, theta_o)")
            offsets = np.arange(TABLE_NNZ, dtype=np.int32)[:, None]
            rows, b = [], []
            for theta in g1_angles:
                start, w = table.design_rows(theta)
                rows.append(_padded_rows(self.n_pad, *(start.astype(np.int32)[None, :] + offsets)))
                b.append(_padded_rows(self.n_pad, *w.T))
            out["rows"], out["b"] = np.concatenate(rows), np.concatenate(b)
        for k in ("feat", "rows", "b"):
            if k in out:
                out[k] = self._layout(out[k], sample_major)
                out[k].flags.writeable = False
        if not tr.ng:  # no G1 table: placeholders the kernels never read
            out.update(table=None, n_u=1, rows=np.zeros((TABLE_NNZ, 1), dtype=np.int32),
                       b=np.zeros((TABLE_NNZ, 1)))
        with _LAYOUTS_LOCK:
            _LAYOUTS[key] = out
            while len(_LAYOUTS) > _LAYOUT_CACHE:
                _LAYOUTS.popitem(last=False)
        return out


class CompiledObjective(_Samples):
    """Objective, gradient and exact Hessian of ``likelihood`` in box coordinates (compiled).

    Parameters
    ----------
    likelihood : Likelihood
        Data and parameter space; evaluations equal ``likelihood.objective`` (per unit
        weight) at ``space.box_to_natural(y)``.

    Raises
    ------
    KernelUnavailable
        No C compiler could build the kernels.
    """

    def __init__(self, likelihood):
        super().__init__(likelihood, sample_major=True)
        self.objective = simd.build_once(
            "objective", self.space, lambda fns: _objective_source(self.kernels.trace, fns))
        self.coef = np.zeros((_ORDERS, self.n_u))
        self._memo: tuple | None = None

    def _sums(self, z: np.ndarray) -> np.ndarray:
        acc = np.empty(self.kernels.trace.kernel.nnz_out(0))
        ptr = ctypes.c_void_p
        self.objective.lib.sgdstat_objective(
            ctypes.c_longlong(self.n_pad), ptr(self.feat.ctypes.data),
            ptr(self.data.ctypes.data), ptr(self.b.ctypes.data), ptr(self.rows.ctypes.data),
            ptr(self.coef.ctypes.data), ctypes.c_longlong(self.n_u), ptr(z.ctypes.data),
            ptr(acc.ctypes.data))
        return acc

    def evaluate(self, y):
        """``(S, grad, hess)`` at full box coordinates ``y`` (shape (d,)): the objective,
        its gradient (d,) and Hessian (d, d). The last result is memoised (IPOPT asks for
        the value, gradient and Hessian at the same point in separate calls)."""
        y = np.asarray(y, dtype=float).reshape(-1)
        memo = self._memo
        if memo is not None and np.array_equal(memo[0], y):
            return memo[1]
        tr = self.kernels.trace
        z, jac = (np.asarray(v) for v in tr.chain(y))
        z = np.ascontiguousarray(z.reshape(-1))
        if self.table is not None:
            self.coef[:] = self.table.coefficient_derivatives(z[self._ia], z[self._ip])
        acc = self._sums(z)
        g = acc[1: 1 + tr.nz]
        upper = np.asarray(ca.DM(tr.hess_sp, acc[1 + tr.nz:]))
        h = upper + np.triu(upper, 1).T
        hess = jac.T @ h @ jac + np.asarray(tr.chain_h(y, g))
        result = (float(acc[0]), jac.T @ g, 0.5 * (hess + hess.T))
        self._memo = (y.copy(), result)
        return result
