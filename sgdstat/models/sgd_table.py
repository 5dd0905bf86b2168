"""Smooth, differentiable SGD masking term G1 from a cached tensor-product B-spline table.

The Smith ``Lambda`` of the Shifted Gamma Distribution (Bagher et al., EGSR 2012) has no
closed form; :func:`sgdstat.models.sgd.sgd_G1` evaluates it by quadrature (NumPy only).
This module tabulates ``G1(theta; alpha, p) = 1 / (1 + Lambda)`` once, as a cubic
B-spline in three coordinates::

    u = log(cot theta)      (data only; fixed knots)
    x = log(alpha)          (clipped to the table range)
    p                       (clipped to the table range)

    G1(theta_n; alpha, p) = sum_j B_j(u_n) c_j(alpha, p),
    c_j(alpha, p)         = sum_{i,k} T[j, i, k] b_i(log alpha) b_k(p).

Because the ``u`` knots are fixed, the basis matrix ``B`` (``n x n_u``, 4 stored entries
per row) depends on the data only (:meth:`G1Table.design`), and the parameters enter
through the short vector ``c(alpha, p)`` (:meth:`G1Table.coefficients`, ``n_u`` entries).
G1 is linear in ``c``, so per sample the value, gradient and Hessian cost 4
multiply-adds each; ``c`` itself is a local tensor-product evaluation (16 active
coefficient columns).

* NumPy: ``B @ c`` (``B @ C`` with ``C`` of shape ``(n_u, nwalkers)`` for batched
  emcee parameters); general broadcasting gathers the 64 active coefficients per point.
* CasADi: ``c`` is a ``casadi.Function`` call node (MX inside, ``never_inline``), so SX
  and MX graphs do not grow with the table; its active-basis search is written with the
  :class:`~sgdstat.backend.Namespace` whitelist (``xp.where``, ``xp.matvec``). The data
  product is emitted as ``sum_r W[:, r] * c[start + r]`` (4 gathers and 4 element-wise
  products), which equals ``xp.matvec(B, c)`` and evaluates faster than CasADi's sparse
  ``mtimes`` (``benchmarks/bench_sgd_table.py``; its numbers:
  ``docs/results.md``, "SGD G1 table and the compiled exact Lambda").

Outside the tabulated ``u`` range:

* ``u >= u_max`` (``theta`` near 0, including ``theta <= 0``): ``G1 = 1`` exactly. The
  table ends where the exact G1 is 1 in double precision for every tabulated
  ``(alpha, p)`` (checked at build time), so the spline reaches 1 there.
* ``u < u_min`` (``theta`` near ``pi/2``): G1 is analytic in ``a = cot theta`` at 0
  (``G1 = a / M1 - a**2 / (2 M1**2) + O(a**3)``, ``M1`` the mean positive slope), so it is
  continued by the cubic ``s1 a + s2 a**2 + s3 a**3`` matching the spline's value and
  first two ``u``-derivatives at ``u_min`` (C2, zero at ``a = 0``). Its error is
  ``O((a_min / M1)**4)``, far below the table error for the default ``u_min``.
* ``theta >= pi/2``: ``G1 = 0`` (a design row of zeros).

Parameters outside the table are clipped: ``alpha`` to ``[alpha_min, alpha_max]``, ``p``
to ``[0, p_max]``; the default table spans the SGD model's bounds
(:mod:`sgdstat.models.specs.sgd`: ``alpha`` in ``[1e-6, 2]``, ``p`` in ``[0, 4]``); the
derivatives with respect to a clipped parameter are 0, and at a bound itself they are
the one-sided derivatives from inside. Finite or infinite inputs never give NaN; with
NumPy a NaN input gives NaN (CasADi: NaN parameters give unspecified finite values).

Accuracy of the default table (:data:`DEFAULT_SPEC`, ``165 x 126 x 95`` coefficients)
against the exact G1: ``tests/unit/test_sgd_table.py`` asserts ``1e-5`` on 1e4 points of
each kind, for ``alpha`` in ``[1e-5, 2]``, ``p`` in ``[0, 3]`` (the contract) and for the
fitter's box ``alpha`` in ``[1e-6, 2]``, ``p`` in ``[0, 4]``, with ``theta`` uniform on
``[0, pi/2)`` and with ``log cot theta`` uniform on ``[-30, 3]`` (grazing angles, where
small ``alpha`` varies). The measured maxima (``benchmarks/bench_sgd_table.py``):
``docs/results.md``, "SGD G1 table and the compiled exact Lambda".

Building it takes ``165 * 126 * 95 ~ 2.0e6`` exact evaluations on one core (its measured
time: the same section).

The table is cached on disk and loaded once per process by
:mod:`sgdstat.models.sgd_table_cache` (:func:`~sgdstat.models.sgd_table_cache.get_table`,
:func:`~sgdstat.models.sgd_table_cache.sgd_G1_smooth`).
"""

from __future__ import annotations

import hashlib
import inspect
import json
import math
import threading
from collections import OrderedDict
from dataclasses import asdict, dataclass, field
from typing import Callable

import casadi as ca
import numpy as np
from scipy import sparse
from scipy.interpolate import BSpline, PPoly, make_interp_spline

from sgdstat.backend import CASADI, NUMPY
from sgdstat.models.specs.sgd import SPEC as _SGD

__all__ = [
    "TABLE_FORMAT_VERSION",
    "Axis",
    "TableSpec",
    "DEFAULT_SPEC",
    "G1Table",
    "build_table",
]

#: Version of the on-disk layout and of the evaluation conventions; bump on any change.
TABLE_FORMAT_VERSION = 1

_HALF_PI = 0.5 * math.pi
_DEGREE = 3
_ORDER = _DEGREE + 1
#: Points per chunk in the general-broadcasting NumPy evaluator (bounds temporaries).
_CHUNK = 1 << 14
#: Distinct angle arrays whose design matrix :meth:`G1Table.design` keeps.
_DESIGN_CACHE = 4
#: Floor of alpha before the logarithm (keeps alpha <= 0 finite; then clipped).
_TINY = 1e-300
#: The SGD model's box (its spec), which the default table spans.
_ALPHA, _P = _SGD.bounds["alpha"], _SGD.bounds["p"]


@dataclass(frozen=True)
class Axis:
    """Piecewise-uniform interpolation sites along one table coordinate.

    Parameters
    ----------
    breaks : tuple of float
        Increasing segment ends, at least two.
    counts : tuple of int
        Number of equal steps in each segment, ``len(breaks) - 1`` entries.
    """

    breaks: tuple[float, ...]
    counts: tuple[int, ...]

    def sites(self) -> np.ndarray:
        """Interpolation sites, shape ``(1 + sum(counts),)``, increasing."""
        if len(self.breaks) != len(self.counts) + 1 or min(self.counts) < 1:
            raise ValueError("need len(breaks) == len(counts) + 1 and counts >= 1")
        parts = [
            np.linspace(a, b, n + 1)[:-1]
            for a, b, n in zip(self.breaks[:-1], self.breaks[1:], self.counts, strict=True)
        ]
        return np.concatenate(parts + [np.array([self.breaks[-1]])])


@dataclass(frozen=True)
class TableSpec:
    """Build parameters of a :class:`G1Table` (all part of the cache version key).

    Parameters
    ----------
    u : Axis
        Sites in ``u = log(cot theta)``; ``u.breaks[-1]`` must be high enough that the
        exact G1 equals 1 there for every tabulated ``(alpha, p)``.
    log_alpha : Axis
        Sites in ``log(alpha)``; its ends are the clipping range of ``alpha``.
    p : Axis
        Sites in ``p``; its ends are the clipping range of ``p``.
    """

    u: Axis = field(default_factory=lambda: Axis((-21.0, 2.5), (164,)))
    log_alpha: Axis = field(
        default_factory=lambda: Axis((math.log(_ALPHA[0]), -4.0, math.log(_ALPHA[1])), (80, 45))
    )
    p: Axis = field(default_factory=lambda: Axis((_P[0], 0.7, 2.2, _P[1]), (14, 50, 30)))

    def key(self) -> dict:
        """JSON-serialisable description of the spec."""
        return asdict(self)


#: Default resolution (see the module docstring for its measured accuracy): steps of
#: 0.143 in ``u``; 0.12 in ``log alpha`` below ``e**-4`` and 0.10 above (where the shift
#: ``alpha`` in ``P22`` changes the shape fastest); in ``p`` 0.05 on ``[0, 0.7]``, 0.03 on
#: ``[0.7, 2.2]`` (for small ``alpha`` the slope density switches there from its
#: ``sqrt(alpha)`` tail to its ``alpha``-wide core, weight ``alpha**(p - 1)``) and 0.06 on
#: ``[2.2, 4]``.
DEFAULT_SPEC = TableSpec()


def _default_exact(theta, alpha, p):
    """Exact G1 by quadrature, imported lazily (it is a NumPy/SciPy-only module)."""
    from sgdstat.models.sgd import sgd_G1

    return sgd_G1(theta, alpha, p)


def _exact_identity(exact: Callable | None) -> dict:
    """Name and source digest of the exact-G1 provider (part of the version key)."""
    if exact is None:
        from sgdstat.models import sgd

        target, name = sgd, "sgdstat.models.sgd.sgd_G1"
    else:
        target = exact
        name = f"{getattr(exact, '__module__', '')}.{getattr(exact, '__qualname__', repr(exact))}"
    try:
        src = inspect.getsource(target)
    except (OSError, TypeError):
        src = name
    return {"name": name, "sha256": hashlib.sha256(src.encode()).hexdigest()}


def _version_key(spec: TableSpec, exact: Callable | None) -> str:
    """Canonical JSON version key: format version, build parameters, exact source."""
    return json.dumps(
        {
            "format": TABLE_FORMAT_VERSION,
            "spec": spec.key(),
            "exact": _exact_identity(exact),
        },
        sort_keys=True,
    )


def _u_of_theta(theta: np.ndarray) -> np.ndarray:
    """``log(cot theta)``: ``+inf`` for ``theta <= 0``, ``-inf`` for ``theta >= pi/2``, NaN kept."""
    inside = (theta > 0) & (theta < _HALF_PI)
    u = -np.log(np.tan(np.where(inside, theta, 0.25 * math.pi)))
    outside = np.where(theta <= 0, np.inf, np.where(theta >= _HALF_PI, -np.inf, np.nan))
    return np.where(inside, u, outside)


def _clip_inside(x, lo, hi, xp):
    """Clip to ``[lo, hi]`` keeping the inside derivative (1) at ``x == lo`` or ``hi``.

    ``xp.clip`` (``fmin``/``fmax``) gives CasADi derivative 1/2 at a tie, which would
    halve gradients at the fitter's bounds (``p = 0``).
    """
    return xp.where(x < lo, lo, xp.where(x > hi, hi, x))


def _log_alpha(alpha, xp):
    """``log(alpha)``, with ``alpha <= 0`` mapped to a finite value below any table."""
    return xp.log(xp.maximum(alpha, _TINY))


class _LocalBasis:
    """The 4 active cubic B-splines along one axis.

    On knot interval ``J`` (of ``n_int`` distinct ones) the active basis functions
    ``start_J .. start_J + 3`` are cubics in ``s = (x - t_J) / h_J`` whose coefficients
    are precomputed with ``PPoly.from_spline``. :meth:`numpy` finds ``J`` by
    ``searchsorted`` (arrays); :meth:`xp` is written with the ``xp`` whitelist for a
    scalar (symbolic) ``x``: a one-hot interval indicator ``e`` built with ``xp.where``
    selects ``w = sum_m s**m (C_m @ e)`` and ``start = start_row @ e``.
    """

    def __init__(self, t: np.ndarray, n: int):
        self.lo_val, self.hi_val = float(t[_DEGREE]), float(t[n])
        brk = np.unique(t[_DEGREE : n + 1])
        lo, hi = brk[:-1], brk[1:]
        h = hi - lo
        knot = np.searchsorted(t, lo, side="right") - 1  # t[knot] = lo, t[knot + 1] = hi
        start = knot - _DEGREE
        local = np.zeros((_ORDER, _ORDER, lo.size))  # (power m, active r, interval J)
        for i in range(n):
            pp = PPoly.from_spline(BSpline(t, np.eye(n)[i], _DEGREE))
            for r in range(_ORDER):
                on = start + r == i
                for m in range(_ORDER):
                    local[m, r, on] = pp.c[_DEGREE - m, knot[on]] * h[on] ** m
        self.lo = lo.reshape(-1, 1)
        # The last interval is closed on the right: its upper bound is never reached.
        self.hi = np.concatenate([hi[:-1], [np.inf]]).reshape(-1, 1)
        self.lo_row = lo.reshape(1, -1)
        self.inv_h_row = (1.0 / h).reshape(1, -1)
        self.start_row = start.astype(float).reshape(1, -1)
        self.local = [local[m] for m in range(_ORDER)]
        self._lo, self._inv_h, self._start = lo, 1.0 / h, start
        self._local_rows = [np.ascontiguousarray(local[m].T) for m in range(_ORDER)]

    def numpy(self, x: np.ndarray):
        """Start indices and active basis values at each point of ``x`` (clipped).

        Parameters
        ----------
        x : ndarray, shape (m,)

        Returns
        -------
        start : ndarray of int, shape (m,)
        w : ndarray, shape (m, 4)
            Values of basis functions ``start + r``, ``r = 0..3`` (NaN where ``x`` is).
        """
        x = np.clip(x, self.lo_val, self.hi_val)
        j = np.searchsorted(self._lo, x, side="right") - 1
        j = np.clip(j, 0, self._lo.size - 1)
        s = ((x - self._lo[j]) * self._inv_h[j])[:, None]
        w = np.take(self._local_rows[_DEGREE], j, axis=0)  # take: faster than fancy indexing
        for m in range(_DEGREE - 1, -1, -1):  # Horner
            w *= s
            w += np.take(self._local_rows[m], j, axis=0)
        return self._start[j], w

    def derivatives(self, x: float):
        """Start index, active basis values and their first and second ``x``-derivatives.

        For a scalar ``x`` (clipped as in :meth:`xp`: derivatives 0 outside the knots).

        Returns
        -------
        start : int
        w, dw, d2w : ndarray, shape (4,)
        """
        xc = min(max(float(x), self.lo_val), self.hi_val)
        j = int(np.clip(np.searchsorted(self._lo, xc, side="right") - 1, 0, self._lo.size - 1))
        s, inv_h = (xc - self._lo[j]) * self._inv_h[j], self._inv_h[j]
        rows = [self._local_rows[m][j] for m in range(_ORDER)]
        w = sum(rows[m] * s**m for m in range(_ORDER))
        dw = sum(m * rows[m] * s ** (m - 1) for m in range(1, _ORDER)) * inv_h
        d2w = sum(m * (m - 1) * rows[m] * s ** (m - 2) for m in range(2, _ORDER)) * inv_h**2
        if xc != x:
            dw, d2w = np.zeros(_ORDER), np.zeros(_ORDER)
        return int(self._start[j]), w, dw, d2w

    def xp(self, x, xp):
        """Start index and active basis values at a scalar ``x`` (clipped to the knots).

        Returns
        -------
        start : scalar expression
            Index of the first active basis function (an integer-valued float).
        w : column expression, shape (4, 1)
            Values of basis functions ``start .. start + 3``.
        """
        x = _clip_inside(x, self.lo_val, self.hi_val, xp)
        e = xp.where(x >= self.lo, 1.0, 0.0) - xp.where(x >= self.hi, 1.0, 0.0)
        s = (x - xp.matvec(self.lo_row, e)) * xp.matvec(self.inv_h_row, e)
        w = xp.matvec(self.local[_DEGREE], e)
        for m in range(_DEGREE - 1, -1, -1):  # Horner
            w = w * s + xp.matvec(self.local[m], e)
        return xp.matvec(self.start_row, e), w


class G1Table:
    """Tensor-product cubic B-spline of the SGD masking term G1.

    Parameters
    ----------
    knots : tuple of 3 ndarray
        Clamped knot vectors along ``(u, log alpha, p)``.
    coef : ndarray, shape (n_u, n_la, n_p)
        B-spline coefficients; ``coef[-1]`` is exactly 1.
    key : str
        Version key the table was built with.

    Notes
    -----
    Use :func:`sgdstat.models.sgd_table_cache.get_table` rather than constructing one.
    Evaluate with :meth:`g1`; for the CasADi fit and batched emcee likelihoods the two
    pieces :meth:`design` (data only) and :meth:`coefficients` (parameters only) can be
    kept apart:
    ``g1 = design(theta) @ coefficients(alpha, p)``.
    """

    def __init__(self, knots, coef, key: str):
        self.knots = tuple(np.asarray(k, dtype=float) for k in knots)
        self.coef = np.asarray(coef, dtype=float)
        self.key = key
        self.n_u, self.n_la, self.n_p = self.coef.shape
        for kn, n in zip(self.knots, self.coef.shape, strict=True):
            if kn.shape != (n + _ORDER,) or np.any(np.diff(kn) < 0):
                raise ValueError("knot vectors do not match the coefficient array")
        if not np.all(self.coef[-1] == 1.0):
            raise ValueError("the last u coefficient must be exactly 1")
        tu = self.knots[0]
        self.u_min, self.u_max = float(tu[_DEGREE]), float(tu[self.n_u])
        self.alpha_min = math.exp(self.knots[1][_DEGREE])
        self.alpha_max = math.exp(self.knots[1][self.n_la])
        self.p_min, self.p_max = float(self.knots[2][_DEGREE]), float(self.knots[2][self.n_p])
        self._extrap = self._low_end_extrapolation()
        self._basis_u = _LocalBasis(self.knots[0], self.n_u)
        self._basis_la = _LocalBasis(self.knots[1], self.n_la)
        self._basis_p = _LocalBasis(self.knots[2], self.n_p)
        self._coef_flat = self.coef.ravel()
        # (log alpha, p, u) layout: the u column of one (alpha, p) corner is contiguous
        self._coef_by_param = np.ascontiguousarray(self.coef.transpose(1, 2, 0))
        # flat offsets of the 4 x 4 x 4 active block (u, log alpha, p) from its corner
        r = np.arange(_ORDER)
        self._block_offsets = (
            r[:, None, None] * (self.n_la * self.n_p) + r[None, :, None] * self.n_p + r
        ).ravel()
        self._design_cache: OrderedDict = OrderedDict()
        self._ca_fn: ca.Function | None = None
        self._last_coefficients: tuple | None = None
        self._lock = threading.Lock()

    def __getstate__(self):
        """Pickle the table data only (caches, lock and CasADi function are rebuilt)."""
        return {"knots": self.knots, "coef": self.coef, "key": self.key}

    def __setstate__(self, state):
        self.__init__(state["knots"], state["coef"], state["key"])

    # ----------------------------------------------------------------- data side
    def _low_end_extrapolation(self) -> np.ndarray:
        """Map from the first 3 coefficients to ``(s1, s2, s3)`` of the low-end cubic.

        Returns
        -------
        M : ndarray, shape (3, 3)
            ``(s1, s2, s3) = M @ c[:3]`` with ``G1 = s1 x + s2 x**2 + s3 x**3``,
            ``x = cot(theta) / exp(u_min)``.
        """
        first3 = BSpline(self.knots[0], np.eye(self.n_u)[:, :3], _DEGREE)  # B_0, B_1, B_2
        derivs = np.array([first3(self.u_min, nu=d) for d in range(3)])  # (order, basis)
        # d^k/du^k of x**m at x = 1 is m**k.
        vander = np.array([[m**k for m in (1, 2, 3)] for k in range(3)], dtype=float)
        return np.linalg.solve(vander, derivs)

    def design_rows(self, theta: np.ndarray):
        """The design matrix's rows as arrays: start column and 4 weights per row.

        Parameters
        ----------
        theta : ndarray, shape (m,)
            Polar angles, radians, as in :meth:`design`.

        Returns
        -------
        start : ndarray of int, shape (m,)
            Row ``i`` has its entries in columns ``start[i] .. start[i] + 3``.
        w : ndarray, shape (m, 4)
            Their values; ``G1_i = w[i] . coefficients(alpha, p)[start[i]:start[i] + 4]``.
            Both are read-only views of the cached :meth:`design` matrix.
        """
        mat = self.design(theta)
        return mat.indices[::_ORDER], mat.data.reshape(-1, _ORDER)

    def _u_weights(self, theta: np.ndarray):
        """Start column and 4 weights of each design row, ``theta`` shape (m,)."""
        u = _u_of_theta(theta)
        start, w = self._basis_u.numpy(u)
        high = u >= self.u_max
        if high.any():
            start[high] = self.n_u - _ORDER
            w[high] = (0.0, 0.0, 0.0, 1.0)  # exactly e_last, so G1 = 1
        low = u < self.u_min
        if low.any():
            x = np.exp(u[low] - self.u_min)
            powers = np.stack([x, x * x, x * x * x], axis=1)
            start[low] = 0
            w[low] = np.pad(powers @ self._extrap, ((0, 0), (0, 1)))
        return start, w

    def design(self, theta) -> sparse.csr_array:
        """Basis matrix of the data angles (depends on ``theta`` only).

        Parameters
        ----------
        theta : array_like, shape (n,)
            Polar angles, radians (any real values; see the module docstring).

        Returns
        -------
        B : scipy.sparse.csr_array, shape (n, n_u)
            4 stored entries per row, in columns ``start .. start + 3`` (zeros for
            ``theta >= pi/2``); ``G1 = B @ coefficients(alpha, p)``. Cached by content
            of ``theta`` (the last four distinct arrays, about 50 MB each at full MERL
            resolution: ``theta_i`` and ``theta_o`` of a likelihood's NumPy model and of
            its compiled kernel, whose angles agree only to rounding) and read-only.
        """
        theta = np.ascontiguousarray(theta, dtype=float)
        if theta.ndim != 1:
            raise ValueError(f"theta must be 1-D, got shape {theta.shape}")
        digest = (theta.size, hashlib.sha256(memoryview(theta).cast("B")).digest())
        with self._lock:
            hit = self._design_cache.get(digest)
            if hit is not None:
                self._design_cache.move_to_end(digest)
                return hit
        start, w = self._u_weights(theta)
        n = theta.size
        cols = (start[:, None] + np.arange(_ORDER)).astype(np.int32)
        mat = sparse.csr_array(
            (w.ravel(), cols.ravel(), np.arange(0, _ORDER * n + 1, _ORDER, dtype=np.int64)),
            shape=(n, self.n_u),
        )
        for arr in (mat.data, mat.indices, mat.indptr):
            arr.flags.writeable = False
        with self._lock:
            self._design_cache[digest] = mat
            while len(self._design_cache) > _DESIGN_CACHE:
                self._design_cache.popitem(last=False)
        return mat

    # ------------------------------------------------------------ parameter side
    def _param_weights(self, alpha: np.ndarray, p: np.ndarray):
        """Start indices and weights along ``log alpha`` and ``p``; inputs shape (m,)."""
        return self._basis_la.numpy(_log_alpha(alpha, NUMPY)), self._basis_p.numpy(p)

    def coefficients(self, alpha, p, *, xp=NUMPY):
        """Coefficient vector ``c(alpha, p)`` of the ``u`` basis.

        Parameters
        ----------
        alpha : float, array_like or CasADi scalar
            SGD alpha (dimensionless, > 0), clipped to ``[alpha_min, alpha_max]``.
        p : float, array_like or CasADi scalar
            SGD p (dimensionless), clipped to ``[p_min, p_max]``.
        xp : Namespace, optional
            ``NUMPY``: ``alpha`` and ``p`` broadcast to a shape ``S``.
            ``CASADI``: scalars (symbols or numbers).

        Returns
        -------
        c : ndarray of shape ``(n_u,) + S``, or CasADi column ``(n_u, 1)``
        """
        if xp is NUMPY:
            a, pp = np.broadcast_arrays(np.asarray(alpha, float), np.asarray(p, float))
            shape = a.shape
            # G1(theta_i) and G1(theta_o) of one Cook-Torrance evaluation share (alpha, p)
            key = (shape, a.tobytes(), pp.tobytes())
            last = self._last_coefficients
            if last is not None and last[0] == key:
                return last[1]
            (sa, wa), (sp, wp) = self._param_weights(a.ravel(), pp.ravel())
            r = np.arange(_ORDER)
            block = self._coef_by_param[(sa[:, None] + r)[:, :, None],
                                        (sp[:, None] + r)[:, None, :]]
            weights = (wa[:, :, None] * wp[:, None, :]).reshape(a.size, _ORDER * _ORDER)
            out = np.einsum("mku,mk->um", block.reshape(a.size, -1, self.n_u), weights)
            out[-1] = 1.0
            out = np.ascontiguousarray(out).reshape((self.n_u,) + shape)
            out.flags.writeable = False
            self._last_coefficients = (key, out)
            return out
        return self._casadi_coefficients()(alpha, p)

    def coefficient_derivatives(self, alpha: float, p: float) -> np.ndarray:
        """``c(alpha, p)`` and its first and second derivatives at one point (NumPy).

        Parameters
        ----------
        alpha, p : float
            As in :meth:`coefficients` (derivatives 0 where a value is clipped).

        Returns
        -------
        ndarray, shape (6, n_u)
            Rows ``c``, ``dc/dalpha``, ``dc/dp``, ``d2c/dalpha2``, ``d2c/dalpha dp``,
            ``d2c/dp2`` (the compiled fit kernel's inputs, :mod:`sgdstat.fit.kernel`).
        """
        alpha = float(alpha)
        la = _log_alpha(alpha, NUMPY)
        sa, wa, dwa, d2wa = self._basis_la.derivatives(la)
        sp, wp, dwp, d2wp = self._basis_p.derivatives(float(p))
        if alpha <= _TINY:
            dwa, d2wa = np.zeros(_ORDER), np.zeros(_ORDER)
        # along log alpha -> alpha: d/da = (1/a) d/dla, d2/da2 = (d2/dla2 - d/dla) / a^2
        ia = 1.0 / max(alpha, _TINY)
        ua, dua, d2ua = wa, dwa * ia, (d2wa - dwa) * ia * ia
        block = self.coef[:, sa : sa + _ORDER, sp : sp + _ORDER]
        pairs = ((ua, wp), (dua, wp), (ua, dwp), (d2ua, wp), (dua, dwp), (ua, d2wp))
        out = np.stack([np.einsum("urq,r,q->u", block, a, b) for a, b in pairs])
        out[:, -1] = 0.0
        out[0, -1] = 1.0
        return out

    def _casadi_coefficients(self) -> ca.Function:
        """``casadi.Function`` ``(alpha, p) -> c`` (MX inside, never inlined; cached).

        Called on SX or MX scalars it adds a single call node, so expression graphs do
        not grow with the table size (``n_u * n_la * n_p`` coefficients); CasADi
        differentiates through it to any order.
        """
        with self._lock:
            if self._ca_fn is None:
                self._ca_fn = self._build_casadi_coefficients()
            return self._ca_fn

    def _build_casadi_coefficients(self) -> ca.Function:
        """Local tensor-product evaluation: 16 gathers of ``n_u`` table entries.

        The active-basis search and weights use the ``CASADI`` whitelist
        (:meth:`_LocalBasis.xp`); the gathers index a constant column with the symbolic
        start indices (an MX-only operation, with zero derivative).
        """
        xp = CASADI
        a, q = ca.MX.sym("alpha"), ca.MX.sym("p")
        ja, wa = self._basis_la.xp(_log_alpha(a, xp), xp)
        jp, wp = self._basis_p.xp(q, xp)
        body = self.coef.copy()
        body[-1] = 0.0  # the last coefficient is added exactly below
        flat = ca.MX(ca.DM(np.transpose(body, (2, 1, 0)).ravel()))
        rows = ca.DM(np.arange(self.n_u, dtype=float))
        e_last = np.zeros(self.n_u)
        e_last[-1] = 1.0
        c = ca.MX(ca.DM(e_last))
        for r in range(_ORDER):
            for k in range(_ORDER):
                base = ((jp + k) * self.n_la + (ja + r)) * self.n_u
                c = c + (wa[r] * wp[k]) * flat[base + rows]
        return ca.Function(
            "sgd_g1_coefficients", [a, q], [c], ["alpha", "p"], ["c"], {"never_inline": True}
        )

    # ---------------------------------------------------------------- evaluation
    def g1(self, theta, alpha, p, *, xp=NUMPY):
        """Smooth SGD masking term ``G1(theta; alpha, p)``.

        Parameters
        ----------
        theta : array_like or casadi.DM
            Polar angle from the normal, radians; numeric data in both backends.
        alpha, p : float, array_like or CasADi scalar
            SGD parameters (see :meth:`coefficients` for clipping).
        xp : Namespace, optional
            ``NUMPY``: all three broadcast (any shapes). ``CASADI``: ``theta`` of ``n``
            values (any shape, flattened), ``alpha`` and ``p`` scalars (SX, MX or
            numbers).

        Returns
        -------
        G1 : ndarray of the broadcast shape, or CasADi column ``(n, 1)``
            In ``[0, 1]`` up to the table error; 1 for ``theta <= 0``, 0 for
            ``theta >= pi/2``.
        """
        if isinstance(theta, (ca.SX, ca.MX)):
            raise TypeError("theta must be numeric data, not a CasADi symbol")
        if isinstance(theta, ca.DM):
            theta = theta.full()
        if xp is not NUMPY:
            return self._g1_casadi(np.asarray(theta, dtype=float).ravel(), alpha, p)
        theta = np.asarray(theta, dtype=float)
        ap = np.broadcast_shapes(np.shape(alpha), np.shape(p))
        shape = np.broadcast_shapes(theta.shape, ap)
        nd = len(shape)
        sth = (1,) * (nd - theta.ndim) + theta.shape
        sap = (1,) * (nd - len(ap)) + ap
        if all(a == 1 or b == 1 for a, b in zip(sth, sap, strict=True)):
            return self._g1_outer(theta, alpha, p, sth, sap, shape)
        return self._g1_pointwise(theta, alpha, p, shape)

    def _g1_casadi(self, theta, alpha, p):
        """``sum_r W[:, r] * c[start + r]``: the product ``design(theta) @ c`` as 4
        gathers and 4 element-wise products (CasADi's sparse ``mtimes`` is slower)."""
        mat = self.design(theta)
        start = mat.indices[::_ORDER]
        w = mat.data.reshape(-1, _ORDER)
        c = self.coefficients(alpha, p, xp=CASADI)
        terms = [
            ca.DM(np.ascontiguousarray(w[:, r])) * c[(start + r).tolist()] for r in range(_ORDER)
        ]
        return (terms[0] + terms[1]) + (terms[2] + terms[3])

    def _g1_outer(self, theta, alpha, p, sth, sap, shape):
        """``theta`` and ``(alpha, p)`` vary along disjoint axes: ``B @ C``."""
        c = self.coefficients(alpha, p).reshape(self.n_u, -1)
        prod = self.design(theta.ravel()) @ c  # (n_theta, n_param)
        both = np.reshape(prod, sth + sap)
        nd = len(shape)
        order = [ax for k in range(nd) for ax in (k, nd + k)]
        return np.transpose(both, order).reshape(shape)

    def _g1_pointwise(self, theta, alpha, p, shape):
        """General broadcasting: gather the 4 x 4 x 4 active coefficients per point."""
        th, a, pp = (
            np.broadcast_to(np.asarray(v, dtype=float), shape).ravel() for v in (theta, alpha, p)
        )
        out = np.empty(th.size)
        for lo in range(0, th.size, _CHUNK):
            sl = slice(lo, lo + _CHUNK)
            su, wu = self._u_weights(th[sl])
            (sa, wa), (sp, wp) = self._param_weights(a[sl], pp[sl])
            base = (su * self.n_la + sa) * self.n_p + sp
            block = np.take(self._coef_flat, base[:, None] + self._block_offsets)
            w = wu[:, :, None, None] * wa[:, None, :, None] * wp[:, None, None, :]
            out[sl] = np.einsum("ij,ij->i", block, w.reshape(-1, _ORDER**3))
        return out.reshape(shape)


# --------------------------------------------------------------------- building
def build_table(spec: TableSpec = DEFAULT_SPEC, exact: Callable | None = None) -> G1Table:
    """Tabulate the exact G1 and interpolate it with a cubic tensor-product B-spline.

    Parameters
    ----------
    spec : TableSpec, optional
        Sites along ``(u, log alpha, p)``.
    exact : callable, optional
        ``exact(theta, alpha, p) -> G1`` broadcasting like NumPy; default
        :func:`sgdstat.models.sgd.sgd_G1`.

    Returns
    -------
    G1Table

    Raises
    ------
    ValueError
        If the exact G1 is not 1 at the top ``u`` site (raise ``spec.u`` upper end) or
        is not finite.

    Notes
    -----
    Interpolation (not-a-knot) along each axis in turn: ``n_u * n_la * n_p`` exact
    evaluations, done one ``log alpha`` site at a time.
    """
    fn = _default_exact if exact is None else exact
    u, la, pv = spec.u.sites(), spec.log_alpha.sites(), spec.p.sites()
    theta = np.arctan(np.exp(-u))
    vals = np.empty((u.size, la.size, pv.size))
    for i, x in enumerate(la):
        g = fn(theta[:, None], math.exp(x), pv[None, :])
        vals[:, i, :] = np.broadcast_to(g, (u.size, pv.size))
    if not np.all(np.isfinite(vals)):
        raise ValueError("exact G1 returned non-finite values")
    if not np.all(vals[-1] == 1.0):
        worst = float(np.max(np.abs(vals[-1] - 1.0)))
        raise ValueError(f"exact G1 at u = {u[-1]} differs from 1 by {worst:.3g}")
    coef = vals
    knots = []
    for axis, x in enumerate((u, la, pv)):
        spl = make_interp_spline(x, coef, k=_DEGREE, axis=axis)
        coef = np.moveaxis(spl.c, 0, axis)
        knots.append(spl.t)
    coef = np.ascontiguousarray(coef)
    coef[-1] = 1.0
    return G1Table(knots, coef, _version_key(spec, exact))
