"""Cook-Torrance rho over the full MERL grid: NumPy vs compiled CasADi, ns per sample.

Run: ``python benchmarks/bench_brdf.py`` (one thread; ``--repeat``, ``--models``).

Grid: the MERL valid set, ``theta_h = (i/90)**2 pi/2``, ``theta_d = j pi/180``,
``phi_d = k pi/180`` (i, j < 90, k < 180) with ``cos theta_i > 0`` and
``cos theta_o > 0`` (about 1.1 million samples).

Timed paths, each the best of ``--repeat`` runs, in ns per sample:

* ``numpy rho``: :func:`sgdstat.models.cook_torrance.brdf` with ``xp=NUMPY``;
  ``numpy rho+grad``: the same plus forward differences (``npar + 1`` evaluations).
* ``casadi rho`` / ``casadi rho+grad``: a compiled kernel built from the same formula.
  The formula is traced once with symbolic angles and parameters
  (``brdf(..., xp=CASADI)``). ``casadi.extract_parametric`` splits off every
  sub-expression of the angles only ("features", evaluated once per data set, not
  timed, as in a fit) and every sub-expression of the parameters only (e.g. the SGD
  normalisation K, evaluated once per call with its Jacobian and chained by hand).
  Extracted quantities that only divide, and parameters that divide per-sample values
  (``tan^2 theta_h / alpha``), are stored as reciprocals, so the SGD kernel has no
  division left (one ``exp`` and one ``log`` per sample). The per-sample remainder and
  its Jacobian are generated as C (``CodeGenerator``), compiled by
  :func:`compile_library` (:func:`sgdstat.fit.cbuild.compile_source`, not cached) with
  ``$CC``/gcc ``-O3 -march=native -ffp-contract=off`` (no FMA contraction: with it the sign of
  ``cos theta_i ~ 1e-17`` at a few grazing bins differs from NumPy's) and run by a C loop
  over the samples generated for each kernel's inputs (``ctypes``; inputs and outputs are
  NumPy memory, shared inputs are not replicated, unlike ``Function.map``'s
  ``reduce_in``).
  The gradient path returns rho and the full Jacobian ``d rho / d params`` (n x npar).
  For SGD the table G1 (:mod:`sgdstat.models.sgd_table`) needs numeric angles: the
  traced formula gets a placeholder symbol per G1 factor, replaced in the kernel by
  ``b . c[rows]`` (the 4 design weights of the sample and the coefficients they select,
  gathered by the loop) with ``c(alpha, p)`` and its Jacobian from the table's CasADi
  coefficient function, once per call.

Each compiled path is checked against NumPy (values, relative) and its Jacobian
against central differences of the NumPy path on a subset; the discrepancies are
printed next to the timings.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import ctypes  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

import casadi as ca  # noqa: E402
import numpy as np  # noqa: E402

from sgdstat.backend import CASADI  # noqa: E402
from sgdstat.fit.cbuild import compile_source  # noqa: E402
from sgdstat.fit.kernel import TABLE_NNZ, DeferredG1  # noqa: E402
from sgdstat.geometry import cos_theta_io  # noqa: E402
from sgdstat.models.cook_torrance import brdf  # noqa: E402
from sgdstat.models.distributions import get_distribution  # noqa: E402

__all__ = ["merl_grid", "CompiledBRDF", "main"]

_BENCH_FLAGS = ("-O3", "-march=native", "-ffp-contract=off", "-fPIC", "-shared")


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


def compile_library(functions, drivers: str, stem: str, flags, *, cache: bool) -> str:
    """Generate C for CasADi ``functions``, append ``drivers`` (C loops calling them) and
    compile a shared library (:func:`sgdstat.fit.cbuild.compile_source`); its path."""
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

PARAMS = {
    "beckmann": dict(rho_d=0.12, rho_s=0.45, m=0.15, F0=0.6, F1=0.1),
    "ggx": dict(rho_d=0.12, rho_s=0.45, alpha=0.15, F0=0.6, F1=0.1),
    "sgd": dict(rho_d=0.12, rho_s=0.45, alpha=0.05, p=0.8, F0=0.6, F1=0.1),
}


def merl_grid():
    """Rusinkiewicz angles of the MERL bins with both cosines positive.

    Returns
    -------
    theta_h, theta_d, phi_d : ndarray, shape (n,)
        Radians, n about 1.1 million.
    """
    i, j, k = np.meshgrid(np.arange(90), np.arange(90), np.arange(180), indexing="ij")
    th = ((i / 90.0) ** 2 * (np.pi / 2)).ravel()
    td = (j * np.pi / 180).ravel()
    pd = (k * np.pi / 180).ravel()
    ci, co = cos_theta_io(th, td, pd)
    keep = (ci > 0) & (co > 0)
    return th[keep], td[keep], pd[keep]


def _n_divisions(expr) -> int:
    f = ca.Function("count", ca.symvar(expr), [expr])
    return sum(f.instruction_id(k) == ca.OP_DIV for k in range(f.n_instructions()))


def _reciprocal_features(expr, wsyms, wexprs):
    """Store ``1 / w`` instead of an extracted sub-expression ``w`` where that removes
    per-sample divisions.

    A per-sample division costs several multiplications; an angle-only feature or a
    parameter-only quantity that only appears as a denominator (``cos^4 theta_h``,
    ``cos_i cos_o``, ``pi / K``) is replaced by its reciprocal (CasADi simplifies
    ``x / (1 / v)`` to ``x * v``); the Jacobian of a parameter-only quantity follows
    from its new expression.
    """
    wexprs = list(wexprs)
    best = _n_divisions(expr)
    for k, w in enumerate(wsyms):
        trial = ca.substitute(expr, w, 1.0 / w)
        n = _n_divisions(trial)
        if n < best:
            expr, best, wexprs[k] = trial, n, 1.0 / wexprs[k]
    return expr, wexprs


def _reciprocal_parameters(expr, sym):
    """Write a parameter ``a`` as ``1 / s`` where that removes per-sample divisions.

    ``x / a`` (``alpha + tan^2 / alpha`` in the SGD lobe) becomes ``x * s``; ``s = 1 / a``
    is then a parameter-only quantity. Returns the expression, the new symbols ``s`` and
    their expressions ``1 / a``.
    """
    best = _n_divisions(expr)
    inv_syms, inv_exprs = [], []
    for name, a in sym.items():
        s = ca.SX.sym(f"inv_{name}")
        trial = ca.substitute(expr, a, 1.0 / s)
        n = _n_divisions(trial)
        if n < best:
            expr, best = trial, n
            inv_syms.append(s)
            inv_exprs.append(1.0 / a)
    return expr, inv_syms, inv_exprs


def _driver_source(fun: ca.Function, layout, width: int) -> str:
    """C loop calling the generated kernel ``fun`` on ``n`` samples, specialised to its inputs.

    ``layout[j]`` says where input ``j`` comes from: ``"sample"`` (``src[j] + i * nnz``),
    ``"shared"`` (``src[j]`` for every sample) or ``("gather", k)`` (the ``width`` values
    ``src[j][rows[k][i * width + t]]``). Strides and widths are compile-time constants and
    the kernel is called by name in the same translation unit, so the compiler can
    inline it; no per-sample loop over inputs remains.
    """
    name = fun.name()
    gathers = [j for j, how in enumerate(layout) if isinstance(how, tuple)]
    row_sets = sorted({layout[j][1] for j in gathers})
    out = [
        f"int sgdstat_drive_{name}(long long int n, const double** src, const int** rows,",
        "                          double** dst, long long int* iw, double* w) {",
        f"  const double* arg[{len(layout)}];",
        f"  double* res[{fun.n_out()}];",
        f"  double g[{max(1, len(gathers))}][{width}];",
        "  long long int i;",
        "  (void)rows;",
    ]
    out += [f"  arg[{j}] = src[{j}];" for j, how in enumerate(layout) if how == "shared"]
    out.append("  for (i = 0; i < n; ++i) {")
    out += [f"    const int* r{k} = rows[{k}] + i * {width};" for k in row_sets]
    for j, how in enumerate(layout):
        if how == "sample":
            out.append(f"    arg[{j}] = src[{j}] + i * {fun.nnz_in(j)};")
        elif isinstance(how, tuple):
            m, k = gathers.index(j), how[1]
            out += [f"    g[{m}][{t}] = src[{j}][r{k}[{t}]];" for t in range(width)]
            out.append(f"    arg[{j}] = g[{m}];")
    out += [f"    res[{o}] = dst[{o}] + i * {fun.nnz_out(o)};" for o in range(fun.n_out())]
    out += [f"    if ({name}(arg, res, iw, w, 0)) return 1;", "  }", "  return 0;", "}", ""]
    return "\n".join(out)


class _Kernel:
    """A generated CasADi kernel called per sample by the C driver loop (no copies)."""

    def __init__(self, lib, fun: ca.Function):
        self.lib, self.name = lib, fun.name()
        n_iw, n_w = work_sizes(lib, [fun])
        self.iw = np.zeros(n_iw, dtype=np.int64)
        self.w = np.zeros(n_w)

    def bind(self, n, inputs, outputs, rows=()):
        """Prepare a call; ``inputs[j]`` is ``(array, how)`` with ``how`` as in the layout of
        :func:`_driver_source` the library was compiled with."""
        n_in, n_out = len(inputs), len(outputs)
        src = (ctypes.c_void_p * n_in)(*(arr.ctypes.data for arr, _ in inputs))
        dst = (ctypes.c_void_p * n_out)(*(o.ctypes.data for o in outputs))
        rws = (ctypes.c_void_p * max(1, len(rows)))(*(r.ctypes.data for r in rows))
        keep = (inputs, outputs, rows, src, dst, rws)
        drive = getattr(self.lib, f"sgdstat_drive_{self.name}")
        drive.restype = ctypes.c_int
        iw, w = self.iw.ctypes.data, self.w.ctypes.data
        args = (ctypes.c_longlong(n), src, rws, dst, ctypes.c_void_p(iw), ctypes.c_void_p(w))

        def run():
            if drive(*args):
                raise RuntimeError(f"{self.name} failed")
            return keep

        return run


class CompiledBRDF:
    """Compiled rho and Jacobian of one model on fixed numeric angles.

    Parameters
    ----------
    model : str
        ``"beckmann"``, ``"ggx"`` or ``"sgd"``.
    theta_h, theta_d, phi_d : ndarray, shape (n,)
        Data angles, radians.

    Notes
    -----
    Per sample the kernel reads its angle-only features (and, for SGD, the table
    design weights and the 4 coefficients they select); per evaluation the
    parameter-only sub-expressions ``q(params)`` and their Jacobian are computed once.
    """

    def __init__(self, model, theta_h, theta_d, phi_d):
        dist = get_distribution(model)
        self.names = dist.param_names
        self.n = n = theta_h.size
        npar = len(self.names)
        sym = {k: ca.SX.sym(k) for k in self.names}
        pv = ca.vertcat(*(sym[k] for k in self.names))
        ang = ca.SX.sym("ang", 3)
        traced = DeferredG1(dist) if dist.name == "sgd" else dist
        expr = brdf(traced, sym, ang[0], ang[1], ang[2], xp=CASADI)
        calls = getattr(traced, "calls", [])
        # angle-only sub-expressions: computed once per data set
        expr, wsyms, wexprs = ca.extract_parametric(expr, ang)
        expr, wexprs = _reciprocal_features(expr, wsyms, wexprs)
        w = ca.vertcat(*wsyms)
        self.n_features = w.numel()
        feat = ca.Function("feat", [ang], [ca.vertcat(*wexprs, *(t for t, _ in calls))])
        # parameter-only sub-expressions: once per evaluation, chained by hand
        (expr,), qsyms, qexprs = ca.extract_parametric([expr], pv)
        expr, inv_syms, inv_exprs = _reciprocal_parameters(expr, sym)
        if inv_syms:
            inv = ca.vertcat(*inv_syms)
            (expr,), q2syms, q2exprs = ca.extract_parametric([expr], ca.vertcat(pv, inv))
            qsyms = list(qsyms) + list(q2syms) + inv_syms
            qexprs = list(qexprs) + [ca.substitute(q, inv, ca.vertcat(*inv_exprs))
                                     for q in q2exprs] + inv_exprs
        expr, qexprs = _reciprocal_features(expr, qsyms, qexprs)
        q = ca.vertcat(*qsyms) if qsyms else ca.SX(0, 1)
        self.n_param_only = q.numel()
        qx = ca.vertcat(*qexprs) if qexprs else ca.SX(0, 1)
        dq = ca.SX.sym("dq", q.numel(), npar)
        pre = ca.Function("pre", [pv], [qx, ca.jacobian(qx, pv)])

        # table G1 factors: g_k = b_k . c[rows_k], b_k the design weights of sample k
        K = TABLE_NNZ
        b = [ca.SX.sym(f"b{k}", K) for k in range(len(calls))]
        cs = [[ca.SX.sym(f"c{k}_{j}", K) for j in range(3)] for k in range(len(calls))]
        g = ca.vertcat(*(s for _, s in calls)) if calls else ca.SX(0, 1)
        jac = ca.jacobian(expr, pv) + ca.mtimes(ca.jacobian(expr, q), dq)
        if calls:
            ia, ip = self.names.index("alpha"), self.names.index("p")
            de_dg = ca.jacobian(expr, g)
            for k in range(len(calls)):
                jac[ia] += de_dg[k] * ca.dot(b[k], cs[k][1])
                jac[ip] += de_dg[k] * ca.dot(b[k], cs[k][2])
            g_val = ca.vertcat(*(ca.dot(b[k], cs[k][0]) for k in range(len(calls))))
            expr, jac = (ca.substitute(e, g, g_val) for e in (expr, jac))
        val_in = [w, *(v for k in range(len(calls)) for v in (b[k], cs[k][0])), q, pv]
        jac_in = [w, *(v for k in range(len(calls)) for v in (b[k], *cs[k])), q, dq, pv]
        kern = ca.Function("rho_k", val_in, [expr])
        kern_j = ca.Function("rho_kj", jac_in, [expr, jac])
        self.n_ops = (kern.n_instructions(), kern_j.n_instructions())
        tables = [("gather", k) for k in range(len(calls))]
        layouts = {
            "feat": ["sample"],
            "rho_k": ["sample", *(h for t in tables for h in ("sample", t)), "shared", "shared"],
            "rho_kj": ["sample", *(h for t in tables for h in ("sample", t, t, t)),
                       "shared", "shared", "shared"],
        }
        functions = [feat, pre, kern, kern_j]
        drivers = "".join(_driver_source(f, layouts[f.name()], TABLE_NNZ)
                          for f in functions if f.name() in layouts)
        path = compile_library(functions, drivers, f"bench_{model}", flags=_BENCH_FLAGS,
                               cache=False)
        lib = ctypes.CDLL(path)
        pre_ext = ca.external("pre", path)

        angles = np.ascontiguousarray(np.stack([theta_h, theta_d, phi_d], axis=1))
        out = np.empty((n, self.n_features + len(calls)))
        _Kernel(lib, feat).bind(n, [(angles, "sample")], [out])()
        self.features = np.ascontiguousarray(out[:, : self.n_features])
        self.params = np.zeros(npar)
        self.q = np.zeros(q.numel())
        self.dq = np.zeros((npar, q.numel()))  # C order = column-major (nq, npar)
        self.rho = np.empty(n)
        self.jac = np.empty((n, npar))  # C order = column-major (npar, n) per sample
        self._pre = pre_ext

        tab_val, tab_jac, rows = [], [], []
        self._coef = None
        if calls:
            from sgdstat.models.sgd_table import get_table

            table = get_table()
            a_, p_ = ca.SX.sym("a"), ca.SX.sym("p")
            cvec = table.coefficients(a_, p_, xp=CASADI)
            dcvec = ca.horzsplit(ca.jacobian(cvec, ca.vertcat(a_, p_)))
            self._coef = (
                ca.Function("coef", [a_, p_], [cvec]),
                ca.Function("coef_jac", [a_, p_], [cvec, *dcvec]),
            )
            self._ia, self._ip = ia, ip
            self.coef = [np.zeros(table.n_u) for _ in range(3)]
            self.weights = []
            for k in range(len(calls)):
                cols, wts = padded_rows(table.design(out[:, self.n_features + k]), K)
                rows.append(np.ascontiguousarray(cols))
                self.weights.append(np.ascontiguousarray(wts))
                tab_val += [(self.weights[k], "sample"), (self.coef[0], ("gather", k))]
                tab_jac += [(self.weights[k], "sample")]
                tab_jac += [(self.coef[j], ("gather", k)) for j in range(3)]
        shared = [(self.q, "shared"), (self.params, "shared")]
        feats = [(self.features, "sample")]
        self._rho = _Kernel(lib, kern).bind(n, feats + tab_val + shared, [self.rho], rows)
        jac_inputs = (
            feats + tab_jac + [(self.q, "shared"), (self.dq, "shared"), (self.params, "shared")]
        )
        self._rho_jac = _Kernel(lib, kern_j).bind(n, jac_inputs, [self.rho, self.jac], rows)

    def _prepare(self, params, jacobian):
        self.params[:] = [params[k] for k in self.names]
        qv, dqv = self._pre(self.params)
        self.q[:] = np.asarray(qv).ravel()
        if jacobian:
            self.dq[:] = np.asarray(dqv).T
        if self._coef is not None:
            vals = self._coef[jacobian](self.params[self._ia], self.params[self._ip])
            for dst, v in zip(self.coef, [vals] if not jacobian else vals, strict=False):
                dst[:] = np.asarray(v).ravel()

    def evaluate(self, params, *, jacobian=False):
        """rho (n,) and, with ``jacobian=True``, also ``d rho / d params`` (n, npar).

        The returned arrays are reused by the next call.
        """
        self._prepare(params, jacobian)
        if jacobian:
            self._rho_jac()
            return self.rho, self.jac
        self._rho()
        return self.rho


def _best(fun, repeat):
    """Best wall-clock and best CPU time (this process) of ``repeat`` calls, seconds."""
    wall, cpu = [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        fun()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return np.array([min(wall), min(cpu)])


def _numpy_fd_grad(model, params, ang):
    base = brdf(model, params, *ang)
    cols = []
    for k in get_distribution(model).param_names:
        h = 1e-7 * max(abs(params[k]), 1e-3)
        cols.append((brdf(model, dict(params, **{k: params[k] + h}), *ang) - base) / h)
    return base, np.stack(cols, axis=1)


def _check(model, params, comp, ang):
    """Max relative value error vs NumPy and Jacobian error vs central differences."""
    rho = comp.evaluate(params).copy()
    ref = brdf(model, params, *ang)
    val_err = float(np.max(np.abs(rho - ref) / np.abs(ref)))
    _, jac = comp.evaluate(params, jacobian=True)
    idx = np.random.default_rng(0).choice(comp.n, 2000, replace=False)
    sub = tuple(a[idx] for a in ang)
    worst = 0.0
    for j, k in enumerate(comp.names):
        h = 1e-6 * max(abs(params[k]), 1e-3)
        fd = (
            brdf(model, dict(params, **{k: params[k] + h}), *sub)
            - brdf(model, dict(params, **{k: params[k] - h}), *sub)
        ) / (2 * h)
        scale = np.max(np.abs(fd)) + 1e-300
        worst = max(worst, float(np.max(np.abs(jac[idx, j] - fd)) / scale))
    return val_err, worst


def main(argv=None):
    """Run the benchmark and print a table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--models", default="beckmann,ggx,sgd")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    models = [m for m in args.models.split(",") if m]
    if "beckmann" not in models:
        models.insert(0, "beckmann")
    ang = merl_grid()
    n = ang[0].size
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    print(f"MERL valid grid: {n} samples; one thread; best of {args.repeat}")
    print(f"machine: {os.cpu_count()} cores, load average {load} (timings scale with load)")
    rows = []
    for model in models:
        params = PARAMS[model]
        t0 = time.perf_counter()
        comp = CompiledBRDF(model, *ang)
        setup = time.perf_counter() - t0
        val_err, jac_err = _check(model, params, comp, ang)
        t_np = _best(lambda m=model, p=params: brdf(m, p, *ang), args.repeat)
        t_np_g = _best(
            lambda m=model, p=params: _numpy_fd_grad(m, p, ang), max(1, args.repeat // 2)
        )
        t_ca = _best(lambda c=comp, p=params: c.evaluate(p), args.repeat)
        t_ca_g = _best(lambda c=comp, p=params: c.evaluate(p, jacobian=True), args.repeat)
        rows.append(
            (model, t_np, t_np_g, t_ca, t_ca_g, comp.n_features, comp.n_ops, setup)
            + (val_err, jac_err)
        )
    ns = 1e9 / n
    for k, clock in enumerate(("wall-clock", "CPU time of this process")):
        print(f"-- {clock} --")
        _table([(r[0], *(t[k] for t in r[1:5]), *r[5:]) for r in rows], ns)
    print("ns/sample; 'rho x', 'r+g x' = NumPy Beckmann rho time / CasADi time (higher is faster);")
    print("feat = angle-only features per sample; ops = kernel instructions (rho / rho+Jacobian);")
    print("numpy r+g uses forward differences (npar + 1 evaluations); casadi r+g is rho and the")
    print("exact Jacobian d rho / d params. Goals: casadi rho <= 30 ns, casadi r+g <= 150 ns.")
    print("On a loaded machine the CPU-time table is the closer estimate of one free core.")


def _table(rows, ns):
    base = rows[0][1]
    print(
        f"{'model':9s} {'numpy rho':>10s} {'numpy r+g':>10s} {'casadi rho':>11s} "
        f"{'casadi r+g':>11s} {'rho x':>7s} {'r+g x':>7s} feat  ops/sample setup_s "
        "val_relerr jac_relerr"
    )
    for model, a, b, c, d, nf, ops, setup, ve, je in rows:
        print(
            f"{model:9s} {a * ns:10.1f} {b * ns:10.1f} {c * ns:11.1f} {d * ns:11.1f} "
            f"{base / c:7.2f} {base / d:7.2f} {nf:4d} {ops[0]:4d}/{ops[1]:<5d} {setup:7.1f} "
            f"{ve:10.1e} {je:10.1e}"
        )


if __name__ == "__main__":
    main()
