"""The exact SGD Lambda quadrature as one compiled C loop over points.

:func:`sgdstat.models.sgd._lambda_over_tan`, the fixed 32 + 48 node quadrature of
:func:`~sgdstat.models.sgd.sgd_lambda` written once for NumPy and CasADi, is traced with
CasADi SX for one point (about 4,000 instructions) and emitted by
:mod:`sgdstat.fit.simd` as a loop over the points, which the compiler vectorises (the
build tiers of :func:`sgdstat.fit.simd.build`: x86-64-v3/v4 and glibc's ``libmvec``
where they work). The library is compiled once per machine (the cache of
:mod:`sgdstat.fit.cbuild`). Like the fit kernels it flushes subnormal numbers to zero, so
it agrees with the NumPy route to rounding, about 1e-13 relative, down to the smallest
normal double, 2.2e-308 (``tests/unit/test_sgd.py``; ``G1 = 1 / (1 + Lambda)`` cannot
see the difference); its speed against the NumPy route:
``docs/results.md``, "SGD G1 table and the compiled exact Lambda".
"""

from __future__ import annotations

import ctypes
import threading

import numpy as np

__all__ = ["compiled_lambda"]

_LOCK = threading.Lock()
_KERNEL: list = []


def _source(code, lanes: int, vector_math) -> str:
    from sgdstat.fit import simd

    pad = "\n      "
    return f"""{simd.PRELUDE}{simd.vector_declarations(code.calls, vector_math)}

/* out[i] = Lambda / tan theta at (a, alpha, p, log K)[i]; n is a multiple of {lanes}. */
int sgdstat_sgd_lambda(long long int n, const double* restrict xa,
                       const double* restrict xalpha, const double* restrict xp,
                       const double* restrict xlogk, double* restrict out) {{
  SGDSTAT_FLUSH_BEGIN
  long long int i0;
  int l;
  {pad[:-4].join(code.invariant)}
  for (i0 = 0; i0 < n; i0 += {lanes}) {{
    for (l = 0; l < {lanes}; ++l) {{
      {pad.join(code.lane)}
      out[i0 + l] = {code.outputs[0]};
    }}
  }}
  SGDSTAT_FLUSH_END
  return 0;
}}
"""


def _build():
    import casadi as ca

    from sgdstat.backend import CASADI
    from sgdstat.fit import simd
    from sgdstat.models.sgd import _lambda_over_tan

    x = ca.SX.sym("x", 4)
    fun = ca.Function("sgd_lambda", [x], [_lambda_over_tan(x[0], x[1], x[2], x[3], CASADI)])
    inputs = ("xa", "xalpha", "xp", "xlogk")
    code = simd.emit(fun, None, lambda i_in, nz: f"{inputs[nz]}[i0 + l]")
    built = simd.build(lambda fns: _source(code, simd.LANES, fns), "sgd_lambda")
    function = built.lib.sgdstat_sgd_lambda
    lanes = simd.LANES

    def evaluate(a, alpha, p, log_k):
        n = len(a)
        padded = -(-n // lanes) * lanes
        cols = np.empty((4, padded))
        for row, v in enumerate((a, alpha, p, log_k)):
            cols[row, :n] = v
            cols[row, n:] = v[-1] if n else 1.0
        out = np.empty(padded)
        ptr = ctypes.c_void_p
        function(ctypes.c_longlong(padded), *(ptr(c.ctypes.data) for c in cols),
                 ptr(out.ctypes.data))
        return out[:n]

    return evaluate


def compiled_lambda():
    """The compiled quadrature, or None without a working C compiler.

    Returns
    -------
    callable or None
        ``f(a, alpha, p, log_k) -> ndarray``: :func:`sgdstat.models.sgd._lambda_over_tan`
        of 1-D float64 arrays of one length (``a = cot theta > 0``, ``log_k = ln K``).
        None when no compiler builds it (one ``RuntimeWarning`` names the reason; the
        caller uses the NumPy route).
    """
    with _LOCK:
        if not _KERNEL:
            from sgdstat.fit.cbuild import compiled_or_none

            _KERNEL.append(compiled_or_none(
                _build, "auto", "the exact SGD Lambda uses the NumPy quadrature"))
        return _KERNEL[0]
