"""Log-likelihood of many parameter points (walkers) at once, vectorised across them in C.

The posterior sampler asks for ``Likelihood.loglike`` at a batch of walkers per step.
This module compiles the per-sample objective ``e`` of the fit kernel's trace
(:class:`sgdstat.fit.kernel._Trace`, traced from the one formula of
:func:`~sgdstat.models.cook_torrance.brdf`, :func:`~sgdstat.data.scales.transform`
and :func:`~sgdstat.fit.likelihood.sample_objective`) into a C loop over the samples
whose inner loop runs over the walkers (:mod:`sgdstat.fit.simd`): sub-expressions of
the sample alone (angle features, data, G1 design weights) are computed once per sample
for all walkers, and the rest runs over ``LANES`` walkers at a time (parameters and
gathered G1 table coefficients stored walker-contiguous), vectorised by the compiler.

Each walker's sum runs over the samples in order and every walker goes through the
same vector path (the batch is padded to a multiple of ``LANES``), so a walker's value
does not depend on the others in its batch. Math library differences give results
equal to ``Likelihood.loglike`` to about ``1e-14`` relative.
"""

from __future__ import annotations

import ctypes

import numpy as np

from sgdstat.fit import simd
from sgdstat.fit.kernel import TABLE_NNZ, _Samples
from sgdstat.fit.likelihood import loglike_from_objective

__all__ = ["BatchLoglike"]

LANES = simd.LANES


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

    code = simd.emit(fun, sample_ref, lane_ref, cbrt=simd.cbrt_pays(vector_math))
    to_z = simd.emit(trace.to_z, None, lambda i_in, nz: f"tl[{nz} * nw + l]", prefix="q")
    stores = [f"zl[{m} * nw + l] = {o};" for m, o in enumerate(to_z.outputs)]
    pad = "\n      "
    return f"""{simd.PRELUDE}{simd.vector_declarations(code.calls | to_z.calls, vector_math)}

/* Per walker l: acc[l] = sum over the n samples of the per-sample objective at the
   walker's parameters theta (d x nw), whose z (nz x nw) is computed into zbuf first.
   nw is a multiple of {LANES}; coef is (n_u x nw), walker-contiguous. */
int sgdstat_value_batch(long long int n, long long int nw, const double* feat,
                        const double* data, const double* b, const int* rows,
                        const double* restrict coef, const double* restrict theta,
                        double* restrict zbuf, double* restrict acc) {{
  SGDSTAT_FLUSH_BEGIN
  long long int i, l0;
  int l;
  (void)b; (void)rows; (void)coef;
  {pad[:-4].join(to_z.invariant)}
  for (l0 = 0; l0 < nw; l0 += {LANES}) {{
    const double* tl = theta + l0;
    double* zl = zbuf + l0;
    for (l = 0; l < {LANES}; ++l) {{
      {pad.join(to_z.lane + stores)}
    }}
  }}
  for (l0 = 0; l0 < nw; ++l0) acc[l0] = 0.0;
  for (i = 0; i < n; ++i) {{
    const double* fi = feat + i * {max(nf, 1)};
    const double* di = data + i * 3;
    const double* bi = b + i * {max(ng, 1) * TABLE_NNZ};
    const int* ri = rows + i * {max(ng, 1) * TABLE_NNZ};
    (void)fi; (void)bi; (void)ri;
    {pad[:-2].join(code.invariant)}
    for (l0 = 0; l0 < nw; l0 += {LANES}) {{
      const double* zl = zbuf + l0;
      const double* cl = coef + l0;
      double* al = acc + l0;
      (void)cl;
      for (l = 0; l < {LANES}; ++l) {{
        {(pad + "  ").join(code.lane)}
        al[l] += {code.outputs[0]};
      }}
    }}
  }}
  SGDSTAT_FLUSH_END
  return 0;
}}
"""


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
        self.batch = simd.build_once("batch", self.space,
                                     lambda fns: _source(self.kernels.trace, fns))

    def __call__(self, natural: dict) -> np.ndarray:
        names = self.space.names
        cols = [np.asarray(natural[k], dtype=float).reshape(-1) for k in names]
        nw = max(c.size for c in cols)
        padded = -(-nw // LANES) * LANES
        theta = np.empty((len(names), padded))
        for j, c in enumerate(cols):
            theta[j, :nw] = c
        theta[:, nw:] = theta[:, nw - 1: nw]
        if self.table is not None:
            coef = self.table.coefficients(theta[self._ia], theta[self._ip])
        else:
            coef = np.zeros((1, padded))
        zbuf = np.empty((self.kernels.trace.nz, padded))
        acc = np.empty(padded)
        ptr = ctypes.c_void_p
        self.batch.lib.sgdstat_value_batch(
            ctypes.c_longlong(self.n), ctypes.c_longlong(padded), ptr(self.feat.ctypes.data),
            ptr(self.data.ctypes.data), ptr(self.b.ctypes.data), ptr(self.rows.ctypes.data),
            ptr(coef.ctypes.data), ptr(theta.ctypes.data), ptr(zbuf.ctypes.data),
            ptr(acc.ctypes.data))
        return loglike_from_objective(self.space.kind, acc[:nw], theta[names.index("sigma"), :nw],
                                      self.total_weight)
