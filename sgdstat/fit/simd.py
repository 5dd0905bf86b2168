"""C loops vectorised by the compiler, emitted from CasADi SX instruction lists.

Both compiled kernels evaluate one traced SX function (:class:`sgdstat.fit.kernel._Trace`)
at many points that differ in some inputs only: the fit objective at one parameter
vector for every sample, the sampler's log-likelihood at every walker for each sample.
:func:`emit` writes the function's instructions as C statements in SSA form and splits
them by what they depend on:

* **invariant** statements use no lane input; they are computed once, outside the loop
  over the lanes (for the fit, everything that depends on the parameters alone);
* **lane** statements run inside ``for (l = 0; l < LANES; ++l)``, which the compiler
  vectorises: no calls but to math functions declared with a SIMD variant
  (:func:`vector_declarations`, glibc's ``libmvec``), and ``fmin``/``fmax`` written as
  selections.

A division by an invariant becomes a multiplication by its reciprocal computed with the
invariants, and a lane value that divides more than once is inverted once.
:func:`build` compiles a source with the widest x86-64 level the CPU reports (the
``-march=x86-64-v4``/``-v3`` flags name an instruction set, so a shared cache stays
safe on a mixed cluster) and the vector math library, and retries with the older
``libmvec`` functions only, then portable and scalar, when a build fails.
"""

from __future__ import annotations

import ctypes
import platform
import threading
from dataclasses import dataclass

import casadi as ca

from sgdstat.fit.cbuild import KernelUnavailable, compile_source

__all__ = [
    "LANES",
    "PRELUDE",
    "Emitted",
    "build",
    "build_once",
    "cbrt_pays",
    "emit",
    "isa_flags",
    "map_source",
    "vector_declarations",
]

LANES = 8
"""Points per vector block (two AVX2 or one AVX-512 register of doubles)."""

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
_LIBRARY_CALLS = {"pow", "atan2", "cbrt", "exp", "log", "log1p", "expm1", "erf", "sin", "cos",
                  "tan", "tanh", "atan", "asin", "acos"}
_CALLS = {op: form.split("(")[0] for op, form in (*_BINARY.items(), *_UNARY.items())
          if form.split("(")[0] in _LIBRARY_CALLS}
"""Operations that call a math library function, by the function's name."""
VECTOR_MATH = ("exp", "log", "pow", "sin", "cos")
"""Functions with a vector variant in every x86-64 ``libmvec`` (glibc >= 2.22)."""
VECTOR_MATH_NEW = ("cbrt", "log1p", "expm1", "erf", "tan", "tanh", "atan", "asin", "acos",
                   "atan2")
"""Vector variants added in glibc 2.35; tried first, dropped when the link fails."""


@dataclass(frozen=True)
class Emitted:
    """C statements of one SX function (see :func:`emit`).

    Attributes
    ----------
    invariant, lane : list of str
        Statements outside and inside the lane loop, in order.
    outputs : list of str
        C names of the output non-zeros of output 0 (index ``nz``).
    calls : set of str
        Math functions the lane statements call.
    """

    invariant: list
    lane: list
    outputs: list
    calls: set


def emit(fun: ca.Function, invariant_ref, lane_ref, prefix: str = "t", *,
         cbrt: bool = False) -> Emitted:
    """C statements computing output 0 of SX ``fun``, split by dependence on the lanes.

    ``lane_ref(i_in, nz)`` gives the C expression of entry ``nz`` of input ``i_in`` when
    it differs between lanes, else None; ``invariant_ref(i_in, nz)`` gives it otherwise.
    Variables are named ``<prefix><k>`` (distinct prefixes keep two functions apart).
    ``cbrt``: emit ``exp(log(x) / 3)`` as ``cbrt(x)``, one library call instead of two.
    The two differ for ``x < 0`` (NaN against a real root); the pattern comes from the
    CasADi backend's cube root (:func:`sgdstat.backend._ca_cbrt`), whose ``x`` is ``|v|``
    or 1, never negative.

    Raises
    ------
    KernelUnavailable
        An operation this emitter does not know (callers fall back to another engine).
    """
    current: dict[int, tuple[str, bool]] = {}  # work register -> (C name, varies per lane)
    invariant, lane, calls, inverses = [], [], set(), {}
    outputs = [None] * fun.nnz_out(0)
    divisors: dict[int, int] = {}  # divisions per work register; CasADi reuses registers,
    for k in range(fun.n_instructions()):  # so an over-count only costs a reciprocal
        if fun.instruction_id(k) == ca.OP_DIV:
            d = fun.instruction_input(k)[1]
            divisors[d] = divisors.get(d, 0) + 1
    origin: dict[str, tuple] = {}  # C name -> (operation, argument C names or constant)
    for k in range(fun.n_instructions()):
        op = fun.instruction_id(k)
        args, res = fun.instruction_input(k), fun.instruction_output(k)
        name = f"{prefix}{k}"
        if op == ca.OP_OUTPUT:
            if res[0] == 0:
                outputs[res[1]] = current[args[0]][0]
            continue
        if op == ca.OP_INPUT:
            ref = lane_ref(args[0], args[1])
            expr, varies = (ref, True) if ref is not None else \
                (invariant_ref(args[0], args[1]), False)
        elif op == ca.OP_CONST:
            expr, varies = repr(float(fun.instruction_constant(k))), False
            origin[name] = (op, float(fun.instruction_constant(k)))
        else:
            ops = [current[a] for a in args]
            varies = any(v for _, v in ops)
            names = [n for n, _ in ops]
            origin[name] = (op, names)
            root = _cube_root_of(names[0], origin) if cbrt and op == ca.OP_EXP else None
            divisor_reused = op == ca.OP_DIV and ops[1][1] and divisors.get(args[1], 0) > 1
            if root is not None:
                expr = f"cbrt({root})"
            elif op == ca.OP_DIV and varies and (not ops[1][1] or divisor_reused):
                if names[1] not in inverses:
                    inverses[names[1]] = f"{prefix}r{k}"
                    (lane if ops[1][1] else invariant).append(
                        f"const double {prefix}r{k} = 1.0 / {names[1]};")
                expr = f"({names[0]} * {inverses[names[1]]})"
            elif op in _BINARY:
                expr = _BINARY[op].format(*names)
            elif op in _UNARY:
                expr = _UNARY[op].format(names[0])
            else:
                raise KernelUnavailable(f"the vector emitter cannot emit CasADi operation {op}")
            if varies and op in _CALLS:
                calls.add("cbrt" if root is not None else _CALLS[op])
        (lane if varies else invariant).append(f"const double {name} = {expr};")
        current[res[0]] = (name, varies)
    if any(o is None for o in outputs):
        raise KernelUnavailable("the traced function leaves an output entry unset")
    return Emitted(invariant, lane, outputs, calls)


PRELUDE = """#include <math.h>
#if defined(__x86_64__) || defined(__SSE2__)
#include <xmmintrin.h>
#define SGDSTAT_FLUSH_BEGIN \\
  const unsigned int sgdstat_csr = _mm_getcsr(); _mm_setcsr(sgdstat_csr | 0x8040);
#define SGDSTAT_FLUSH_END _mm_setcsr(sgdstat_csr);
#else
#define SGDSTAT_FLUSH_BEGIN
#define SGDSTAT_FLUSH_END
#endif
"""
"""Head of every emitted source. ``SGDSTAT_FLUSH_BEGIN``/``END`` bracket a kernel's body:
on x86 they set the flush-to-zero and denormals-are-zero bits of MXCSR and restore the
caller's value, so subnormal numbers (below 2.2e-308, e.g. ``exp`` of the far tail of a
narrow lobe) count as 0 instead of taking the processor's slow path (that path's cost on the
Beckmann objective: ``docs/results.md``, "Fit")."""


def map_source(signature: str, code, vector_math, setup=(), stores=()) -> str:
    """C source of an element-wise kernel over ``n`` samples.

    ``int <signature>`` (which declares ``n``) runs the ``setup`` lines and ``code``'s
    invariants once, then ``code``'s lane statements and ``stores`` for every ``i < n`` in
    a loop the compiler vectorises (``GCC ivdep``: the caller's outputs never overlap,
    which the compiler cannot prove for an unknown ``n``), between
    ``SGDSTAT_FLUSH_BEGIN``/``END`` (:data:`PRELUDE`).

    Parameters
    ----------
    signature : str
        Name and parameter list, e.g. ``"f(long long int n, const double* x)"``.
    code : the result of :func:`emit`
    vector_math : sequence of str
        Vector math functions the compiler can call (:func:`vector_declarations`).
    setup, stores : sequence of str
        C statements.
    """
    pad = "\n    "
    return f"""{PRELUDE}{vector_declarations(code.calls, vector_math)}

int {signature} {{
  SGDSTAT_FLUSH_BEGIN
  long long int i;
  {pad[:-2].join([*setup, *code.invariant])}
  _Pragma("GCC ivdep")
  for (i = 0; i < n; ++i) {{
    {pad.join([*code.lane, *stores])}
  }}
  SGDSTAT_FLUSH_END
  return 0;
}}
"""


def _cube_root_of(name: str, origin: dict) -> str | None:
    """``x`` when ``name`` is ``log(x) / 3``, else None."""
    op, args = origin.get(name, (None, None))
    if op != ca.OP_DIV or origin.get(args[1]) != (ca.OP_CONST, 3.0):
        return None
    op, inner = origin.get(args[0], (None, None))
    return inner[0] if op == ca.OP_LOG else None


def vector_declarations(calls, allowed) -> str:
    """Declarations giving the math functions in ``calls & allowed`` a SIMD variant."""
    out = []
    for f in sorted(set(calls) & set(allowed)):
        args = "double, double" if f in ("pow", "atan2") else "double"
        out.append(f'__attribute__((simd("notinbranch"), const, nothrow)) double {f}({args});')
    return "\n".join(out)


def cbrt_pays(vector_math) -> bool:
    """Whether to emit cube roots as ``cbrt`` (:func:`emit`): when it has a vector variant
    in this build, or in a scalar build (a scalar ``cbrt`` costs less than ``exp`` and
    ``log``); not when only ``exp`` and ``log`` vectorise."""
    return "cbrt" in vector_math or not vector_math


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


BASE_FLAGS = ("-O3", "-fPIC", "-shared", "-ffp-contract=off", "-fno-math-errno",
              "-fno-trapping-math", "-fno-builtin-sin", "-fno-builtin-cos")
"""Flags of every tier: no FMA contraction; math functions without ``errno`` and
comparisons without traps, which lets the compiler vectorise selections and calls; no
built-in ``sin``/``cos`` (the compiler would fuse a pair into ``sincos``, which has no
declared vector variant, and give up vectorising the loop)."""


@dataclass
class Built:
    """A loaded library and the tier it was built with."""

    lib: ctypes.CDLL
    vector_math: tuple
    flags: tuple


def build(make_source, stem: str) -> Built:
    """Compile ``make_source(vector_math)`` (C source for the given SIMD-declared math
    functions) with the best tier that builds and links; see the module docstring.

    Raises
    ------
    KernelUnavailable
        No tier builds (the message holds the last compiler error).
    """
    isa = isa_flags() + ("-Wl,--no-undefined",)
    tiers = (
        (VECTOR_MATH + VECTOR_MATH_NEW, isa, ("-lmvec", "-lm")),
        (VECTOR_MATH, isa, ("-lmvec", "-lm")),
        ((), (), ("-lm",)),
    )
    error = None
    for math_fns, flags, libs in tiers:
        try:
            path = compile_source(make_source(math_fns), stem, BASE_FLAGS + flags, libs=libs)
            return Built(ctypes.CDLL(path), tuple(math_fns), tuple(flags))
        except (KernelUnavailable, OSError) as exc:
            error = exc
    raise KernelUnavailable(str(error))


_BUILT: dict = {}
_BUILT_LOCK = threading.Lock()


def build_once(stem: str, space, make_source) -> Built:
    """:func:`build` of ``make_source`` for one parameter space, once per process
    (keyed by ``stem`` and the space's model, kind and names)."""
    key = (stem, space.model, space.kind, space.names)
    with _BUILT_LOCK:
        found = _BUILT.get(key)
        if found is None:
            found = _BUILT[key] = build(make_source, f"{stem}_{space.model}_{space.kind}")
        return found
