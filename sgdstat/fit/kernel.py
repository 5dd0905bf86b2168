"""Compiled fit objective: value, gradient and exact Hessian summed by one C loop.

The fit objective of :class:`~sgdstat.fit.likelihood.Likelihood` is a sum over samples,
``S(y) = sum_i (w_i / W) s(T(y_i) - T(f_i(theta(y))))`` (``s`` from
:func:`~sgdstat.fit.likelihood.sample_objective`, ``T`` from
:func:`~sgdstat.fit.likelihood.transform`, ``f_i`` from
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

The feature map and ``theta -> z`` are CasADi-generated C compiled with the portable
:data:`~sgdstat.fit.cbuild.FLAGS`; the objective loop with the tiers of
:func:`sgdstat.fit.simd.build`. Libraries are cached under ``<cache_dir>/kernels/``
(:mod:`sgdstat.fit.cbuild`) by a digest of their source and flags, so each is built once
per machine and model/likelihood kind. :class:`KernelUnavailable` is raised when no
compiler works; callers then fall back to the symbolic CasADi objective
(``engine="symbolic"`` in :mod:`sgdstat.fit.mle`).
"""

from __future__ import annotations

import ctypes
import os
import tempfile
import threading

import casadi as ca
import numpy as np

from sgdstat.backend import CASADI
from sgdstat.fit import simd
from sgdstat.fit.cbuild import FLAGS, KernelUnavailable, compile_source, compiler
from sgdstat.fit.likelihood import sample_objective, transform
from sgdstat.models.cook_torrance import brdf
from sgdstat.models.distributions import Distribution, get_distribution

__all__ = [
    "TABLE_NNZ",
    "DeferredG1",
    "KernelUnavailable",
    "CompiledObjective",
    "FLAGS",
    "compile_library",
    "compiler",
    "work_sizes",
    "padded_rows",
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


def padded_rows(mat, width):
    """Column indices and weights of a CSR matrix with at most ``width`` entries per row.

    Returns
    -------
    cols : ndarray of int32, shape (n, width)
    weights : ndarray, shape (n, width)
        Padding entries have column 0 and weight 0.
    """
    csr = mat.tocsr()
    nnz = np.diff(csr.indptr)
    if nnz.size and nnz.max() > width:
        raise ValueError(f"design rows have up to {nnz.max()} entries, expected <= {width}")
    cols = np.zeros((csr.shape[0], width), dtype=np.int32)
    weights = np.zeros((csr.shape[0], width))
    pos = np.arange(width)[None, :] < nnz[:, None]
    cols[pos] = csr.indices
    weights[pos] = csr.data
    return cols, weights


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

    Attributes: ``feat`` (angles (3) -> features and the G1 angles), ``kernel``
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
        dist = get_distribution(space.model)
        traced = DeferredG1(dist) if dist.name == "sgd" else dist
        rho = brdf(traced, {n: nat[n] for n in space.model_names}, ang[0], ang[1], ang[2],
                   xp=CASADI)
        calls = getattr(traced, "calls", [])
        rho, fsyms, fexprs = ca.extract_parametric(rho, ang)
        self.nf = len(fsyms)
        self.ng = len(calls)
        self.feat = ca.Function("feat", [ang], [ca.vertcat(*fexprs, *(t for t, _ in calls))])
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


def _map_driver(fun: ca.Function) -> str:
    """C loop ``<name>_map(n, in, out)`` applying ``fun`` (one input, one output) to ``n``
    contiguous rows."""
    name, nin, nout = fun.name(), fun.nnz_in(0), fun.nnz_out(0)
    return "\n".join([
        f"int {name}_map(long long int n, const double* in, double* out,",
        "             long long int* iw, double* w) {",
        "  const double* arg[1];",
        "  double* res[1];",
        "  long long int i;",
        "  for (i = 0; i < n; ++i) {",
        f"    arg[0] = in + i * {nin};",
        f"    res[0] = out + i * {nout};",
        f"    if ({name}(arg, res, iw, w, 0)) return 1;",
        "  }",
        "  return 0;",
        "}",
        "",
    ])


def compile_library(functions, drivers: str, stem: str, flags=FLAGS, *,
                    cache: bool = True) -> str:
    """Generate C for CasADi ``functions``, append ``drivers`` (C loops calling them) and
    compile a shared library with :func:`compile_source`; returns its path.

    Raises
    ------
    KernelUnavailable
        No C compiler, or the compile failed (the message holds the compiler's errors).
    """
    with tempfile.TemporaryDirectory() as work:
        cg = ca.CodeGenerator("kernel.c", {"with_header": False})
        for f in functions:
            cg.add(f)
        cg.generate(work + os.sep)
        with open(os.path.join(work, "kernel.c")) as fh:
            source = fh.read() + drivers
    return compile_source(source, stem, flags, cache=cache)


def work_sizes(lib, functions):
    """Integer and real work-array lengths covering every generated function in ``lib``."""
    sizes = []
    for f in functions:
        sz = [ctypes.c_longlong() for _ in range(4)]
        getattr(lib, f"{f.name()}_work")(*(ctypes.byref(x) for x in sz))
        sizes.append((sz[2].value, sz[3].value))
    return max(1, max(s[0] for s in sizes)), max(1, max(s[1] for s in sizes))


class _Library:
    """The per-sample feature map and ``theta -> z`` of one parameter space, compiled
    (trace, ctypes library, work arrays)."""

    def __init__(self, space):
        self.trace = tr = _Trace(space)
        functions = (tr.feat, tr.to_z)
        drivers = _map_driver(tr.feat) + _map_driver(tr.to_z)
        path = compile_library(functions, drivers, f"{space.model}_{space.kind}")
        try:
            self.lib = ctypes.CDLL(path)
        except OSError as exc:
            raise KernelUnavailable(f"cannot load {path}: {exc}") from exc
        n_iw, n_w = work_sizes(self.lib, functions)
        self.iw = np.zeros(n_iw, dtype=np.int64)
        self.w = np.zeros(n_w)
        self.lock = threading.Lock()

    def map(self, fun: ca.Function, rows: np.ndarray) -> np.ndarray:
        """``fun`` (``feat`` or ``to_z``) applied to each row of ``rows``, shape (n, nnz_out)."""
        rows = np.ascontiguousarray(rows, dtype=float)
        n = rows.shape[0]
        out = np.empty((n, fun.nnz_out(0)))
        ptr = ctypes.c_void_p
        with self.lock:
            rc = getattr(self.lib, f"{fun.name()}_map")(
                ctypes.c_longlong(n), ptr(rows.ctypes.data), ptr(out.ctypes.data),
                ptr(self.iw.ctypes.data), ptr(self.w.ctypes.data))
        if rc:
            raise RuntimeError(f"{fun.name()} kernel failed")
        return out


_LIBRARIES: dict = {}
_LIB_LOCK = threading.Lock()


def _library(space) -> _Library:
    key = (space.model, space.kind, space.names)
    with _LIB_LOCK:
        lib = _LIBRARIES.get(key)
        if lib is None:
            lib = _LIBRARIES[key] = _Library(space)
        return lib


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

    code = simd.emit(fun, lambda i_in, nz: f"z[{nz}]", lane_ref)
    nout, lanes = len(code.outputs), simd.LANES
    pad = "\n      "
    sums = pad.join(f"acc[{m}][l] += {o};" for m, o in enumerate(code.outputs))
    return f"""#include <math.h>
{simd.vector_declarations(code.calls, vector_math)}

int sgdstat_objective(long long int n, const double* restrict featT,
                      const double* restrict dataT, const double* restrict bT,
                      const int* restrict rowsT, const double* restrict coef,
                      long long int n_u, const double* restrict z, double* restrict out) {{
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
  return 0;
}}
"""


_OBJECTIVES: dict = {}
_OBJ_LOCK = threading.Lock()


def _objective_library(space, trace) -> simd.Built:
    key = (space.model, space.kind, space.names)
    with _OBJ_LOCK:
        lib = _OBJECTIVES.get(key)
        if lib is None:
            lib = _OBJECTIVES[key] = simd.build(lambda fns: _objective_source(trace, fns),
                                                f"objective_{space.model}_{space.kind}")
        return lib


class _Samples:
    """A likelihood's samples laid out for the kernels: angle features, data columns
    ``(T(y), w / W, cos theta_i)``, G1 design rows and weights.

    ``sample_major=False``: arrays ``(n, k)`` (one sample's values together, for the
    walker-batched kernel); ``True``: ``(k, n_pad)`` with ``n_pad`` the next multiple of
    ``simd.LANES`` and zero-weight copies of the first sample as padding (for the
    sample-vectorised objective).

    Raises
    ------
    KernelUnavailable
        No C compiler could build the kernels.
    """

    def __init__(self, likelihood, *, sample_major: bool = False):
        L = likelihood
        self.space = space = L.space
        self.lib = _library(space)
        tr = self.lib.trace
        out = self.lib.map(tr.feat, np.stack([L.theta_h, L.theta_d, L.phi_d], axis=1))
        self.n = L.n
        self.total_weight = L.total_weight
        data = np.stack([L.target, L.weight / L.total_weight, L.cos_i], axis=1)
        if tr.ng:
            from sgdstat.models.sgd_table import get_table

            self.table = get_table()
            parts = [padded_rows(self.table.design(out[:, tr.nf + k]), TABLE_NNZ)
                     for k in range(tr.ng)]
            cols = {"rows": np.concatenate([p[0] for p in parts], axis=1),
                    "b": np.concatenate([p[1] for p in parts], axis=1)}
            self.n_u = self.table.n_u
            self._ia, self._ip = space.names.index("alpha"), space.names.index("p")
        else:  # no G1 table: placeholders the kernels never read
            self.table, self.n_u, cols = None, 1, {}
            self.rows = np.zeros((1, TABLE_NNZ), dtype=np.int32)
            self.b = np.zeros((1, TABLE_NNZ))
        cols.update(feat=out[:, : tr.nf], data=data)
        if sample_major:
            self.n_pad = -(-self.n // simd.LANES) * simd.LANES
            take = np.concatenate([np.arange(self.n), np.zeros(self.n_pad - self.n, int)])
            cols = {k: v[take].T for k, v in cols.items()}
            cols["data"][1, self.n:] = 0.0  # the padding copies sample 0 with weight 0
        for k, v in cols.items():
            setattr(self, k, np.ascontiguousarray(v))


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
        self.objective = _objective_library(self.space, self.lib.trace)
        self.coef = np.zeros((_ORDERS, self.n_u))
        self._memo: tuple | None = None

    def _sums(self, z: np.ndarray) -> np.ndarray:
        acc = np.empty(self.lib.trace.kernel.nnz_out(0))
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
        tr = self.lib.trace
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
