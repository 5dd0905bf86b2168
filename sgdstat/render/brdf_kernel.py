"""The Cook-Torrance BRDF of a few parameter sets as one compiled C loop over samples.

A sphere render evaluates one fitted model, with the three channels' parameters, at about
ten million direction pairs (:class:`sgdstat.render.analytic.AnalyticBRDF`).
:func:`~sgdstat.models.cook_torrance.brdf_at` of the model is traced with CasADi SX for
one sample and ``n_sets`` parameter sets, on the columns of a NumPy
:class:`~sgdstat.models.cook_torrance.Geometry` (``theta_h, cos theta_d, theta_i,
theta_o, 1 / (cos theta_i cos theta_o)``), so both routes start from the same numbers.
The parameter sets' common sub-expressions of the angles (``cos theta_h``,
``tan theta_i``, ...) are computed once per sample (``casadi.cse``), those of the
parameters alone (the SGD normalisation ``K``, ``rho_s / pi``) once per call, outside
the loop; :mod:`sgdstat.fit.simd` emits the rest as a loop that the compiler vectorises
(its build tiers), built once per machine and model (the cache of
:mod:`sgdstat.fit.cbuild`): the parameters are inputs, not constants of the source.

A G1 that needs numeric angles (the SGD table, ``ModelSpec.g1_table``) is evaluated by
NumPy with the very call of the NumPy route and enters the loop as per-sample values
(the placeholders of :class:`sgdstat.fit.kernel.DeferredG1`).

Like the fit kernels, the loop flushes subnormal numbers to zero (see
:data:`sgdstat.fit.simd.PRELUDE`), and its ``exp``, ``erf``, ``tan`` are the vector math
library's, so it agrees with the NumPy route to rounding, not bit for bit:
``tests/unit/test_brdf_kernel.py`` asserts 1e-12 relative on the three models with
angles down to 1e-9 rad from the horizon, except for values below 1e-290 1/sr.
"""

from __future__ import annotations

import ctypes
import threading

import numpy as np

from sgdstat.models.registry import get_model

__all__ = ["GEOMETRY_COLUMNS", "CompiledBRDF", "compiled_brdf"]

GEOMETRY_COLUMNS = ("theta_h", "cos_d", "theta_i", "theta_o", "inv_cc")
"""The :class:`~sgdstat.models.cook_torrance.Geometry` attributes the loop reads per sample
(besides the mask ``vis``)."""

_LOCK = threading.Lock()
_BUILT: dict = {}


class _TracedGeometry:
    """Symbolic stand-in of a :class:`~sgdstat.models.cook_torrance.Geometry`: its columns
    are SX inputs, ``vis`` is true (the loop applies the mask)."""

    def __init__(self, columns):
        for k, name in enumerate(GEOMETRY_COLUMNS):
            setattr(self, name, columns[k])
        self.vis = True


def _trace(model, n_sets: int):
    """``(function, table_g1)``: SX ``f(geometry (5), g1 (2 n_sets), z (n_sets x k))`` ->
    the BRDF of every set (``n_sets``); ``g1`` holds ``G1(theta_i), G1(theta_o)`` of each
    set when ``table_g1`` (else it is unused)."""
    import casadi as ca

    from sgdstat.backend import CASADI
    from sgdstat.fit.kernel import DeferredG1
    from sgdstat.models.cook_torrance import brdf_at

    spec = get_model(model)
    traced = DeferredG1(spec.distribution) if spec.g1_table else spec.distribution
    geo = ca.SX.sym("geo", len(GEOMETRY_COLUMNS))
    names = spec.param_names
    z = ca.SX.sym("z", n_sets, len(names))
    out = []
    for s in range(n_sets):
        params = {n: z[s, j] for j, n in enumerate(names)}
        out.append(brdf_at(traced, params, _TracedGeometry(geo), xp=CASADI))
    calls = getattr(traced, "calls", [])
    if calls:  # the loop reads set s's G1(theta_i), G1(theta_o) as placeholders 2s, 2s + 1
        angles = [geo[GEOMETRY_COLUMNS.index(a)] for a in ("theta_i", "theta_o")] * n_sets
        if len(calls) != len(angles) or not all(
                ca.is_equal(t, a) for (t, _), a in zip(calls, angles, strict=True)):
            raise RuntimeError("the traced G1 calls are not G1(theta_i), G1(theta_o) per set")
    g1 = ca.vertcat(*(g for _, g in calls)) if calls else ca.SX.sym("g1", 0)
    return ca.Function("brdf", [geo, g1, z], [ca.cse(ca.vertcat(*out))]), bool(calls)


def _source(code, n_sets: int, vector_math) -> str:
    """C source of ``sgdstat_brdf``: the traced BRDF at ``n`` samples; ``cols`` are the
    geometry columns, ``g1i``/``g1o`` the table G1 values (``n_sets x n``: with one set's
    values side by side the loop vectorises, with the sets interleaved GCC 12 does not;
    unused without a table), ``ok`` the mask; ``out`` is ``n x n_sets``, 0 where ``ok``
    is 0."""
    from sgdstat.fit import simd

    rows = [f"const double* restrict c{k} = cols[{k}];" for k in range(len(GEOMETRY_COLUMNS))]
    stores = [f"out[{n_sets} * i + {s}] = ok[i] ? {o} : 0.0;"
              for s, o in enumerate(code.outputs)]
    signature = ("sgdstat_brdf(long long int n, const double* const* cols, "
                 "const double* restrict g1i, const double* restrict g1o, "
                 "const unsigned char* restrict ok, const double* restrict z, "
                 "double* restrict out)")
    return simd.map_source(signature, code, vector_math, ["(void)g1i; (void)g1o;", *rows],
                           stores)


class CompiledBRDF:
    """:func:`~sgdstat.models.cook_torrance.brdf_at` of one model for ``n_sets`` parameter
    sets, compiled (see the module docstring).

    Parameters
    ----------
    model : str
        A registered model (``"sgd"``, ``"beckmann"``, ``"ggx"``).
    n_sets : int, optional
        Parameter sets per call (default 3: R, G, B).

    Raises
    ------
    KernelUnavailable
        No C compiler could build the loop.
    """

    def __init__(self, model, n_sets: int = 3):
        from sgdstat.fit import simd

        self.spec = spec = get_model(model)
        self.n_sets = n_sets
        fun, self.table_g1 = _trace(spec, n_sets)

        def lane_ref(i_in, nz):
            if i_in == 0:
                return f"c{nz}[i]"
            if i_in == 1:  # set s, G1(theta_i) then G1(theta_o)
                s, t = divmod(nz, 2)
                return f"{('g1i', 'g1o')[t]}[{s} * n + i]"
            return None

        code = simd.emit(fun, lambda i_in, nz: f"z[{nz}]", lane_ref)
        self._lib = simd.build(lambda fns: _source(code, n_sets, fns),
                               f"brdf_{spec.name}_{n_sets}").lib

    def __call__(self, params, geometry, mask=None):
        """The BRDF in 1/sr, shape ``geometry``'s broadcast shape with its last axis
        (of size 1) replaced by ``n_sets``.

        Parameters
        ----------
        params : mapping of str to array_like, shape (n_sets,)
            The model's parameters, one value per set.
        geometry : Geometry
            NumPy geometry whose columns have a last axis of size 1
            (:func:`sgdstat.render.analytic.rgb_geometry`).
        mask : array_like of bool, optional
            Broadcast against ``geometry.vis``; 0 where false (as ``where(mask, ., 0)``).

        Returns
        -------
        ndarray
            Equals ``brdf_at(model, params, geometry)`` to rounding (module docstring).
        """
        names = self.spec.param_names
        z = np.array([np.broadcast_to(np.asarray(params[k], dtype=float), (self.n_sets,))
                      for k in names]).reshape(-1)  # column-major (set, parameter)
        cols = [getattr(geometry, k) for k in GEOMETRY_COLUMNS]
        shape = np.broadcast_shapes(*(np.shape(c) for c in cols), np.shape(geometry.vis))
        if shape[-1:] != (1,):
            raise ValueError(f"geometry columns need a last axis of size 1, got {shape}")
        ok = np.broadcast_to(geometry.vis, shape)[..., 0]
        if mask is not None:
            ok = ok & np.asarray(mask, dtype=bool)
        ok = np.ascontiguousarray(ok, dtype=np.uint8)
        cols = [np.ascontiguousarray(np.broadcast_to(c, shape), dtype=float) for c in cols]
        n = ok.size
        if self.table_g1:
            dist = self.spec.distribution
            g1 = [np.ascontiguousarray(np.moveaxis(np.broadcast_to(
                dist.G1(getattr(geometry, k), params), shape[:-1] + (self.n_sets,)), -1, 0))
                for k in ("theta_i", "theta_o")]
        else:
            g1 = [np.zeros(1), np.zeros(1)]
        out = np.empty(shape[:-1] + (self.n_sets,))
        ptr = ctypes.c_void_p
        col_ptrs = (ptr * len(cols))(*(c.ctypes.data for c in cols))
        self._lib.sgdstat_brdf(ctypes.c_longlong(n), col_ptrs, ptr(g1[0].ctypes.data),
                               ptr(g1[1].ctypes.data), ptr(ok.ctypes.data),
                               ptr(z.ctypes.data), ptr(out.ctypes.data))
        return out


def compiled_brdf(model, n_sets: int = 3, engine: str = "auto"):
    """The compiled BRDF of ``model`` (built once per process), or None.

    Parameters
    ----------
    model : str
        A registered model.
    n_sets : int, optional
        Parameter sets per call (default 3).
    engine : {"auto", "compiled", "symbolic"}, optional
        ``"symbolic"``: None (the caller uses the NumPy route); ``"auto"``: None, with one
        ``RuntimeWarning``, when no C compiler works; ``"compiled"``: raise then.

    Returns
    -------
    CompiledBRDF or None

    Raises
    ------
    KernelUnavailable
        With ``engine="compiled"`` and no working compiler.
    ValueError
        For an unknown engine.
    """
    from sgdstat.fit.cbuild import check_engine, compiled_or_none

    if check_engine(engine, "render") == "symbolic":
        return None
    key = (get_model(model).name, n_sets)
    with _LOCK:
        if _BUILT.get(key) is None and not (key in _BUILT and engine == "auto"):
            _BUILT[key] = compiled_or_none(lambda: CompiledBRDF(model, n_sets), engine,
                                           "the BRDF is evaluated with NumPy")
        return _BUILT[key]
