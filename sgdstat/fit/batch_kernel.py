"""Log-likelihood of many parameter points (walkers) at once, vectorised across them in C.

The posterior sampler asks for ``Likelihood.loglike`` at a batch of walkers per step.
This module compiles the per-sample objective ``e`` of the fit kernel's trace
(:class:`sgdstat.fit.kernel._Trace`, traced from the one formula of
:func:`~sgdstat.models.cook_torrance.brdf`, :func:`~sgdstat.fit.likelihood.transform`
and :func:`~sgdstat.fit.likelihood.sample_objective`) into a C loop over the samples
whose inner loop runs over the walkers, emitted from CasADi's SX instruction list:

* sub-expressions of the sample alone (its angle features, data and G1 design weights)
  are computed once per sample for all walkers, and a division by one becomes a
  multiplication by its reciprocal;
* the rest runs over ``LANES`` walkers at a time (the parameters and the gathered G1
  table coefficients are stored walker-contiguous), which the compiler turns into SIMD
  code, with the vector math functions of glibc's ``libmvec`` for ``exp``, ``log`` and
  the like when the library links.

Each walker's sum runs over the samples in order and every walker goes through the
same vector path (the batch is padded to a multiple of ``LANES``), so a walker's value
does not depend on the others in its batch. The library is built with the widest
x86-64 level the CPU reports (``-march=x86-64-v4`` or ``-v3``, which name an
instruction set, so a shared cache stays safe on a mixed cluster); if that fails it is
rebuilt with fewer vector functions, then portable and scalar. Math library
differences give results equal to ``Likelihood.loglike`` to about ``1e-14`` relative.
"""

from __future__ import annotations

import ctypes
import platform
import threading

import casadi as ca
import numpy as np

from sgdstat.fit.kernel import TABLE_NNZ, KernelUnavailable, _Samples, compile_source
from sgdstat.fit.likelihood import loglike_from_objective

__all__ = ["LANES", "BatchLoglike", "isa_flags"]

LANES = 8
"""Walkers per vector block (two AVX2 or one AVX-512 register of doubles)."""

_BINARY = {
    ca.OP_ADD: "({0} + {1})", ca.OP_SUB: "({0} - {1})", ca.OP_MUL: "({0} * {1})",
    ca.OP_DIV: "({0} / {1})", ca.OP_LT: "(double)({0} < {1})",
    ca.OP_LE: "(double)({0} <= {1})", ca.OP_EQ: "(double)({0} == {1})",
    ca.OP_NE: "(double)({0} != {1})", ca.OP_AND: "(double)({0} && {1})",
    ca.OP_OR: "(double)({0} || {1})", ca.OP_IF_ELSE_ZERO: "({0} ? {1} : 0.0)",
    # fmin/fmax (NaN loses) as selections, which vectorise where the calls do not
    ca.OP_FMIN: "(({0} < {1} || {1} != {1}) ? {0} : {1})",
    ca.OP_FMAX: "(({0} > {1} || {1} != {1}) ? {0} : {1})", ca.OP_POW: "pow({0}, {1})",
    ca.OP_CONSTPOW: "pow({0}, {1})", ca.OP_ATAN2: "atan2({0}, {1})",
    ca.OP_COPYSIGN: "copysign({0}, {1})",
}
_UNARY = {
    ca.OP_ASSIGN: "{0}", ca.OP_NEG: "(-{0})", ca.OP_SQ: "({0} * {0})",
    ca.OP_TWICE: "(2.0 * {0})", ca.OP_INV: "(1.0 / {0})", ca.OP_NOT: "(double)(!{0})",
    ca.OP_FABS: "fabs({0})", ca.OP_SQRT: "sqrt({0})", ca.OP_FLOOR: "floor({0})",
    ca.OP_CEIL: "ceil({0})", ca.OP_SIGN: "(double)(({0} > 0) - ({0} < 0))",
    ca.OP_EXP: "exp({0})", ca.OP_LOG: "log({0})", ca.OP_LOG1P: "log1p({0})",
    ca.OP_EXPM1: "expm1({0})", ca.OP_ERF: "erf({0})", ca.OP_SIN: "sin({0})",
    ca.OP_COS: "cos({0})", ca.OP_TAN: "tan({0})", ca.OP_TANH: "tanh({0})",
    ca.OP_ATAN: "atan({0})", ca.OP_ASIN: "asin({0})", ca.OP_ACOS: "acos({0})",
}
_CALLS = {op: form.split("(")[0] for op, form in (*_BINARY.items(), *_UNARY.items())
          if form[0].isalpha() and not form.startswith("fabs")}
"""Operations that call a math library function, by the function's name."""
_VECTOR_MATH = ("exp", "log", "pow", "sin", "cos")  # in every x86-64 libmvec (glibc >= 2.22)
_VECTOR_MATH_NEW = ("log1p", "expm1", "erf", "tan", "tanh", "atan", "asin", "acos", "atan2")
"""Vector variants added in glibc 2.35; tried first, dropped when the link fails."""


def _emit(fun: ca.Function, sample_ref, lane_ref):
    """C statements computing the scalar output of SX ``fun``, split in two blocks.

    ``sample_ref(i_in, nz)`` / ``lane_ref(i_in, nz)`` give the C expression of input
    ``i_in``'s entry ``nz`` (``lane_ref`` returns None for inputs that do not vary over
    the walkers). Returns ``(outer, inner, out, calls)``: statements per sample, statements
    per walker, the output's C name and the math functions the inner block calls.
    """
    current: dict[int, tuple[str, bool]] = {}  # work register -> (C name, varies per lane)
    outer, inner, calls, inverses = [], [], set(), {}
    out = None
    for k in range(fun.n_instructions()):
        op = fun.instruction_id(k)
        args, res = fun.instruction_input(k), fun.instruction_output(k)
        name = f"t{k}"
        if op == ca.OP_OUTPUT:
            out = current[args[0]]
            continue
        if op == ca.OP_INPUT:
            lane = lane_ref(args[0], args[1])
            expr, varies = (lane, True) if lane is not None else \
                (sample_ref(args[0], args[1]), False)
        elif op == ca.OP_CONST:
            expr, varies = repr(float(fun.instruction_constant(k))), False
        else:
            ops = [current[a] for a in args]
            varies = any(v for _, v in ops)
            names = [n for n, _ in ops]
            if op == ca.OP_DIV and varies and not ops[1][1]:  # divide by a sample quantity
                if names[1] not in inverses:
                    inverses[names[1]] = f"r{k}"
                    outer.append(f"const double r{k} = 1.0 / {names[1]};")
                expr = f"({names[0]} * {inverses[names[1]]})"
            elif op in _BINARY:
                expr = _BINARY[op].format(*names)
            elif op in _UNARY:
                expr = _UNARY[op].format(names[0])
            else:
                raise KernelUnavailable(f"the batch kernel cannot emit CasADi operation {op}")
            if varies and op in _CALLS:
                calls.add(_CALLS[op])
        (inner if varies else outer).append(f"const double {name} = {expr};")
        current[res[0]] = (name, varies)
    if out is None:
        raise KernelUnavailable("the traced function has no output")
    return outer, inner, out, calls


def _source(trace, vector_math) -> str:
    """The C source of ``sgdstat_value_batch`` for a kernel trace (see the module docstring).

    ``vector_math``: math functions declared with a SIMD variant.
    """
    fun, nf, ng = trace.value, trace.nf, trace.ng
    last = fun.n_in() - 1

    def sample_ref(i_in, nz):
        if i_in == 0:
            return f"fi[{nz}]"
        if i_in == 1:
            return f"di[{nz}]"
        return f"bi[{(i_in - 2) // 2 * TABLE_NNZ + nz}]"

    def lane_ref(i_in, nz):
        if i_in == last:
            return f"zl[{nz} * nw + l]"
        if i_in >= 2 and i_in % 2 == 1:
            return f"cl[ri[{(i_in - 3) // 2 * TABLE_NNZ + nz}] * nw + l]"
        return None

    outer, inner, out, calls = _emit(fun, sample_ref, lane_ref)
    simd = "".join(f'__attribute__((simd("notinbranch"))) double {f}(double);\n'
                   for f in sorted(calls & set(vector_math)) if f not in ("pow", "atan2"))
    simd += "".join(f'__attribute__((simd("notinbranch"))) double {f}(double, double);\n'
                    for f in sorted(calls & set(vector_math)) if f in ("pow", "atan2"))
    pad = "\n      "
    return f"""#include <math.h>
{simd}
/* Per walker l: acc[l] = sum over the n samples of the per-sample objective.
   nw is a multiple of {LANES}; coef is (n_u x nw) and z (nz x nw), walker-contiguous. */
int sgdstat_value_batch(long long int n, long long int nw, const double* feat,
                        const double* data, const double* b, const int* rows,
                        const double* restrict coef, const double* restrict z,
                        double* restrict acc) {{
  long long int i, l0;
  int l;
  (void)b; (void)rows; (void)coef;
  for (l0 = 0; l0 < nw; ++l0) acc[l0] = 0.0;
  for (i = 0; i < n; ++i) {{
    const double* fi = feat + i * {max(nf, 1)};
    const double* di = data + i * 3;
    const double* bi = b + i * {max(ng, 1) * TABLE_NNZ};
    const int* ri = rows + i * {max(ng, 1) * TABLE_NNZ};
    (void)fi; (void)bi; (void)ri;
    {pad[:-2].join(outer)}
    for (l0 = 0; l0 < nw; l0 += {LANES}) {{
      const double* zl = z + l0;
      const double* cl = coef + l0;
      double* al = acc + l0;
      (void)cl;
      for (l = 0; l < {LANES}; ++l) {{
        {(pad + "  ").join(inner)}
        al[l] += {out[0]};
      }}
    }}
  }}
  return 0;
}}
"""


def isa_flags() -> tuple:
    """``-march=x86-64-v4`` or ``-v3`` when this CPU (Linux ``/proc/cpuinfo``) has the
    instruction sets of that level, else ``()``."""
    if platform.machine().lower() not in ("x86_64", "amd64"):
        return ()
    try:
        with open("/proc/cpuinfo") as fh:
            line = next((ln for ln in fh if ln.startswith("flags")), "")
    except OSError:
        return ()
    have = set(line.split(":", 1)[-1].split())
    v3 = {"avx", "avx2", "bmi1", "bmi2", "f16c", "fma", "abm", "movbe", "xsave"}
    v4 = v3 | {"avx512f", "avx512bw", "avx512cd", "avx512dq", "avx512vl"}
    if v4 <= have:
        return ("-march=x86-64-v4",)
    if v3 <= have:
        return ("-march=x86-64-v3",)
    return ()


_BASE_FLAGS = ("-O3", "-fPIC", "-shared", "-ffp-contract=off", "-fno-math-errno",
               "-fno-trapping-math")


class _BatchLibrary:
    """The compiled batch kernel of one parameter space (tries the tiers in turn)."""

    def __init__(self, space, trace):
        stem = f"batch_{space.model}_{space.kind}"
        vector = ("-Wl,--no-undefined",)
        tiers = (
            (_VECTOR_MATH + _VECTOR_MATH_NEW, isa_flags() + vector, ("-lmvec", "-lm")),
            (_VECTOR_MATH, isa_flags() + vector, ("-lmvec", "-lm")),
            ((), (), ("-lm",)),
        )
        errors = []
        for math_fns, flags, libs in tiers:
            try:
                path = compile_source(_source(trace, math_fns), stem, _BASE_FLAGS + flags,
                                      libs=libs)
                self.lib = ctypes.CDLL(path)
            except (KernelUnavailable, OSError) as exc:
                errors.append(str(exc))
                continue
            self.vector_math = tuple(math_fns)
            self.flags = flags
            return
        raise KernelUnavailable("; ".join(errors[-1:]))


_BATCH: dict = {}
_BATCH_LOCK = threading.Lock()


def _batch_library(space, trace) -> _BatchLibrary:
    key = (space.model, space.kind, space.names)
    with _BATCH_LOCK:
        lib = _BATCH.get(key)
        if lib is None:
            lib = _BATCH[key] = _BatchLibrary(space, trace)
        return lib


class BatchLoglike(_Samples):
    """``likelihood.loglike`` for a batch of walkers by one compiled, vectorised loop.

    Parameters
    ----------
    likelihood : Likelihood

    Calling it with ``natural`` (each of ``space.names`` as floats or arrays of shape
    (nw,) or (nw, 1)) returns ``array[nw]``, equal to ``likelihood.loglike(natural)`` to
    rounding: the loop sums every walker's fit objective ``S`` over the samples and
    :func:`~sgdstat.fit.likelihood.loglike_from_objective` gives the log-likelihood.

    Raises
    ------
    KernelUnavailable
        No C compiler could build the kernels.
    """

    def __init__(self, likelihood):
        super().__init__(likelihood)
        self.batch = _batch_library(self.space, self.lib.trace)

    def __call__(self, natural: dict) -> np.ndarray:
        names = self.space.names
        cols = np.broadcast_arrays(*(np.asarray(natural[k], dtype=float).reshape(-1)
                                     for k in names))
        theta = np.stack(cols, axis=1)
        nw = theta.shape[0]
        padded = -(-nw // LANES) * LANES
        if padded > nw:
            theta = np.concatenate([theta, np.repeat(theta[-1:], padded - nw, axis=0)])
        z = np.ascontiguousarray(self.lib.map(self.lib.trace.to_z, theta).T)
        if self.table is not None:
            coef = np.ascontiguousarray(
                self.table.coefficients(theta[:, self._ia], theta[:, self._ip]))
        else:
            coef = np.zeros((1, padded))
        acc = np.empty(padded)
        ptr = ctypes.c_void_p
        self.batch.lib.sgdstat_value_batch(
            ctypes.c_longlong(self.n), ctypes.c_longlong(padded), ptr(self.feat.ctypes.data),
            ptr(self.data.ctypes.data), ptr(self.b.ctypes.data), ptr(self.rows.ctypes.data),
            ptr(coef.ctypes.data), ptr(z.ctypes.data), ptr(acc.ctypes.data))
        return loglike_from_objective(self.space.kind, acc[:nw], theta[:nw, names.index("sigma")],
                                      self.total_weight)
