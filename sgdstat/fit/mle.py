"""Maximum-likelihood fits of one channel with IPOPT (CasADi, exact derivatives).

Procedure of :func:`fit_channel` (documented in ``docs/likelihood.md``):

1. **Design of starts.** A deterministic grid of candidate lobe shapes (the model's
   ``start_grid``, :mod:`sgdstat.models.registry`: ``log alpha x p`` for SGD, ``log m`` for
   Beckmann, ``log alpha`` for GGX). At each shape the model is linear in
   ``(rho_d, rho_s, rho_s F0, rho_s F1)``; a bounded linear least-squares solve (rows
   scaled by ``1 / (3 y^(2/3))``, the derivative of the cube root, so it approximates the
   cube-root residual) gives ``rho_d, rho_s, F0, F1``, then projected onto the constraints.
2. **Multi-start** on a stratified subsample (:func:`sgdstat.dataset.subsample` of
   ``subsample`` samples, default the schema's ``fit.subsample``; all data when smaller):
   the candidates are ranked by their objective and IPOPT runs from the best
   :data:`N_STARTS`; the best optimum wins and the starts summary counts the runs within
   ``1e-6`` relative of it.
3. **Polish** the best optimum on a larger stratified subsample (``intermediate=50000``)
   and then on all samples (warm-started IPOPT; skipped when the subsample is the data).
4. **Noise parameters** (closed form for the Gaussian kinds, jointly optimised for
   Student-t) and the **Laplace** covariance (:mod:`sgdstat.fit.laplace`).

The NLP is posed in the box coordinates ``y`` of :class:`~sgdstat.fit.transforms.ParameterSpace`
(``log alpha``, ``log m``; the rest linear), the bounds are IPOPT box constraints and
``F0 - F1 <= 1`` one linear constraint. The objective is
:meth:`~sgdstat.fit.likelihood.Likelihood.objective` divided by its value at the start (so
IPOPT's tolerances are relative); the gradient and Hessian are exact, from generated C
(the ``"compiled"`` engine, :mod:`sgdstat.fit.kernel`: value, gradient and exact Hessian
summed by a C loop, handed to IPOPT as a CasADi callback) or from CasADi AD of one
vectorised MX expression over the data (``"symbolic"``: no compiler; slower, and its
construction costs seconds per sample geometry), see :data:`sgdstat.fit.cbuild.ENGINES`.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import time
import warnings
import weakref
from dataclasses import asdict, dataclass, field

import casadi as ca
import numpy as np
from scipy.optimize import lsq_linear

from sgdstat.backend import CASADI
from sgdstat.config import DEFAULTS
from sgdstat.fit.likelihood import Likelihood
from sgdstat.fit.transforms import parameter_space
from sgdstat.models.registry import get_model

__all__ = [
    "N_STARTS",
    "RELATIVE_TIE",
    "FitConvergenceWarning",
    "FitResult",
    "IpoptProblem",
    "NEAR_ACTIVE",
    "REJECT_MARGIN",
    "refine_active",
    "polish",
    "start_points",
    "linear_start",
    "fit_channel",
    "objective_at",
    "to_jsonable",
]

N_STARTS = 4
"""IPOPT runs from the best ``N_STARTS`` candidates (ranked by their linear-start objective)."""

_ACCEPTED = {"Solve_Succeeded", "Solved_To_Acceptable_Level"}
_KKT_RTOL = 1e-9

RELATIVE_TIE = 1e-6
"""Starts whose objective is within this relative distance of the best count as reaching it."""

_POLISH_OPTIONS = {
    "warm_start_init_point": "yes",
    "mu_init": 1e-9,
    "bound_push": 1e-12,
    "bound_frac": 1e-12,
    "warm_start_bound_push": 1e-12,
    "warm_start_bound_frac": 1e-12,
    "warm_start_mult_bound_push": 1e-12,
}
"""IPOPT options of the full-data polish: start from the multi-start optimum and its
multipliers with a small barrier parameter instead of re-centring it."""

_IPOPT_DEFAULTS = {
    "tol": 1e-10,
    "acceptable_tol": 1e-7,
    "max_iter": 300,
    "mu_strategy": "adaptive",
    "print_level": 0,
    "sb": "yes",
}


class FitConvergenceWarning(RuntimeWarning):
    """The fit did not converge (see ``FitResult.success``); the result is returned."""


@dataclass
class FitResult:
    """Result of one channel's maximum-likelihood fit (JSON-serialisable via :meth:`to_dict`).

    Attributes
    ----------
    material, channel : str
        Labels of the data.
    model, kind : str
        Model and likelihood kind.
    names : list of str
        Natural parameter names (model then noise), the order of ``z`` and ``covariance``.
    params : dict
        Natural parameters at the optimum (model and noise).
    objective : float
        :meth:`Likelihood.objective` at the optimum (per unit weight).
    loglike : float
        Weighted log-likelihood at the optimum (``inf`` for an exact fit with ``sigma = 0``).
    status : str
        IPOPT's return status of the final solve.
    success : bool
        Converged: IPOPT's ``Solve_Succeeded`` or ``Solved_To_Acceptable_Level``, or
        ``Search_Direction_Becomes_Too_Small`` with ``kkt_residual`` below ``1e-9`` times
        the objective scale (an exact optimum of noise-free data).
    iterations : int
        IPOPT iterations of the final solve (polish, or the best start without polish).
    inf_du : float
        IPOPT's final (scaled) dual infeasibility.
    kkt_residual : float
        ``max |grad f + lam_x + A^T lam_g|`` of the final solve, in objective units per
        box coordinate (the optimality measure independent of IPOPT's scaling).
    wall_time : float
        Seconds for the whole fit (starts, polish, noise, Laplace).
    n_samples : int
        Samples in the likelihood (all data, not the subsample).
    total_weight : float
        ``sum_i w_i``.
    n_subsample : int
        Samples used for the multi-start.
    starts : dict
        ``n_starts``, ``n_success``, ``n_within_tol`` (within :data:`RELATIVE_TIE` of the
        best subsample objective), ``tol``, ``objectives``.
    active : list of str
        Bounds/constraints active at the optimum (``"rho_s>=lo"``, ``"F0-F1<=c"`` ...).
    z : list of float or None
        Optimum in unconstrained coordinates (moved into the interior, see
        :mod:`sgdstat.fit.transforms`).
    covariance : list of list of float or None
        Laplace covariance in ``z`` (``names`` order).
    std_errors : dict or None
        Delta-method standard errors in natural units.
    hessian_pd : bool or None
        Whether the negative log-likelihood Hessian in ``z`` was positive definite.
    extra : dict
        ``cpu_seconds`` per stage (setup, candidates, multistart, polish_<n>, laplace).
    """

    material: str
    channel: str
    model: str
    kind: str
    names: list
    params: dict
    objective: float
    loglike: float
    status: str
    success: bool
    iterations: int
    inf_du: float
    kkt_residual: float
    wall_time: float
    n_samples: int
    total_weight: float
    n_subsample: int
    starts: dict
    active: list
    z: list | None = None
    covariance: list | None = None
    std_errors: dict | None = None
    hessian_pd: bool | None = None
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """Plain-Python dict (non-finite floats as the strings ``"inf"``, ``"-inf"``, ``"nan"``)."""
        return to_jsonable(asdict(self))

    def to_json(self, **kw) -> str:
        """JSON text of :meth:`to_dict`."""
        return json.dumps(self.to_dict(), **kw)


def to_jsonable(v):
    """``v`` with NumPy scalars/arrays as Python values and non-finite floats as strings."""
    if isinstance(v, dict):
        return {str(k): to_jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [to_jsonable(x) for x in v]
    if isinstance(v, (np.floating, float)):
        f = float(v)
        return f if math.isfinite(f) else str(f)
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, np.bool_):
        return bool(v)
    if isinstance(v, np.ndarray):
        return to_jsonable(v.tolist())
    return v


# ------------------------------------------------------------------------ NLP
_SOLVERS: dict = {}
_CACHE_SIZE = 6


def _geometry_key(likelihood: Likelihood) -> str:
    """Digest of the sample geometry (angles, ``cos_i``) and of the model and kind."""
    h = hashlib.sha1()
    for col in (likelihood.theta_h, likelihood.theta_d, likelihood.phi_d, likelihood.cos_i):
        h.update(np.ascontiguousarray(col).tobytes())
    return h.hexdigest()


def _compiled_objective(likelihood: Likelihood, engine: str):
    """The likelihood's compiled objective (cached on it), or None for the symbolic engine."""
    from sgdstat.fit.cbuild import check_engine, compiled_or_none
    from sgdstat.fit.kernel import CompiledObjective

    if check_engine(engine, "fit") == "symbolic":
        return None
    cached = likelihood.__dict__.get("_compiled_objective")
    if cached is not None:
        return cached
    compiled = compiled_or_none(lambda: CompiledObjective(likelihood), engine,
                                "using the symbolic CasADi objective (slower)", stacklevel=3)
    if compiled is not None:
        likelihood.__dict__["_compiled_objective"] = compiled
    return compiled


class _ObjectiveCallback(ca.Callback):
    """The compiled objective of an :class:`IpoptProblem` as a CasADi function of ``y``.

    ``order`` 0 is ``y -> f``; its Jacobian is the ``order`` 1 callback
    ``(y, f) -> grad^T``, whose Jacobian is ``order`` 2, ``(y, f, grad^T) -> (hess, 0)``
    (CasADi's signature of a Jacobian: every input, then every nominal output).
    ``problem`` is a weak proxy: the problem owns the solver that owns this callback.
    """

    def __init__(self, problem, order):
        ca.Callback.__init__(self)
        self.problem = problem
        self.order, self.k = order, len(problem.names)
        self._children = []  # CasADi does not own Python callbacks: keep them alive
        self.construct(f"fit_objective_{order}", {})

    def get_n_in(self):
        return self.order + 1

    def get_n_out(self):
        return 2 if self.order == 2 else 1

    def get_sparsity_in(self, i):
        return [ca.Sparsity.dense(self.k, 1), ca.Sparsity.dense(1, 1),
                ca.Sparsity.dense(1, self.k)][i]

    def get_sparsity_out(self, i):
        if self.order == 2:
            return ca.Sparsity.dense(self.k, self.k) if i == 0 else ca.Sparsity(self.k, 1)
        return ca.Sparsity.dense(1, 1 if self.order == 0 else self.k)

    def eval(self, arg):
        y = np.asarray(arg[0], dtype=float).reshape(-1)
        value = self.problem.evaluate(y)[self.order]
        if self.order == 0:
            return [value]
        if self.order == 1:
            return [ca.DM(value).T]
        return [ca.DM(value), ca.DM(self.k, 1)]

    def has_jacobian(self):
        return self.order < 2

    def get_jacobian(self, name, inames, onames, opts):
        child = _ObjectiveCallback(self.problem, self.order + 1)
        self._children.append(child)
        return child


class IpoptProblem:
    """IPOPT over the box coordinates of ``likelihood.space`` restricted to ``names``.

    Compiled engine: the objective is a CasADi callback around the likelihood's
    :class:`~sgdstat.fit.kernel.CompiledObjective` (built once per likelihood). Symbolic
    engine: the measured values and weights are the NLP's parameter vector and the
    angles are numeric constants, so the CasADi problem (whose construction over a
    million samples costs seconds) is built once per sample geometry, model, kind,
    bounds and options and reused from a small in-process cache: the three channels of
    a MERL file, and files on the same grid, share it.

    Parameters
    ----------
    likelihood : Likelihood
    names : tuple of str
        Coordinates optimised (the model parameters for Gaussian kinds, all for Student-t).
    fixed : dict, optional
        Natural values of the other coordinates (e.g. model parameters when profiling the
        noise of Student-t).
    ipopt : dict, optional
        IPOPT options overriding the defaults.
    engine : {"auto", "compiled", "symbolic"}, optional
        How the objective and its exact derivatives are evaluated
        (:data:`sgdstat.fit.cbuild.ENGINES`).
    """

    def __init__(self, likelihood: Likelihood, names, *, fixed=None, ipopt=None,
                 engine: str = "auto"):
        self.likelihood = likelihood
        space = likelihood.space
        self.names = tuple(names)
        self.index = [space.names.index(n) for n in self.names]
        lo, hi = space.box_bounds()
        self.lbx, self.ubx = lo[self.index], hi[self.index]
        fixed_y = space.to_box({n: (fixed or {}).get(n, 1.0) for n in space.names})
        lin = space.linear_constraint()
        if lin is not None and "F0" in self.names:
            row = np.array([lin[0][space.names.index(n)] for n in self.names])
            self.A = row.reshape(1, -1)
            self.ubg, self.lbg = np.array([lin[1]]), np.array([-np.inf])
        else:
            self.A = np.zeros((0, len(self.names)))
            self.ubg = self.lbg = np.zeros(0)
        options = {**_IPOPT_DEFAULTS, **(ipopt or {})}
        self._compiled = _compiled_objective(likelihood, engine)
        self.engine = "symbolic" if self._compiled is None else "compiled"
        if self._compiled is not None:
            self._fixed_y = fixed_y
            self._callback = _ObjectiveCallback(weakref.proxy(self), 0)
            self.solver = self._nlpsol(self._callback, options)
            self._data = np.zeros(0)
            return
        key = (space.model, space.kind, repr(sorted(space.bounds.items())), self.names,
               tuple(np.round(fixed_y, 15)) if fixed else None,
               repr(sorted(options.items())), _geometry_key(likelihood))
        self._data = likelihood.symbolic_data()[2]
        cached = _SOLVERS.get(key)
        if cached is None:
            cached = self._build(fixed_y, options)
            _SOLVERS[key] = cached
            while len(_SOLVERS) > _CACHE_SIZE:
                _SOLVERS.pop(next(iter(_SOLVERS)))
        self.solver, self._f, self._grad_f, self._hess_l = cached

    def _build(self, fixed_y, options):
        """The nlpsol and its derivative functions; the data enter as the NLP parameter."""
        space = self.likelihood.space
        y = ca.MX.sym("y", len(self.names))
        scale = ca.MX.sym("scale")
        data, data_sym, _ = self.likelihood.symbolic_data()
        parts = [y[self.names.index(n)] if n in self.names else fixed_y[j]
                 for j, n in enumerate(space.names)]
        nat = space.box_to_natural(ca.vertcat(*parts), xp=CASADI)
        f = self.likelihood.objective(nat, xp=CASADI, data=data)
        solver = self._nlpsol(f, options, y=y, p=ca.vertcat(scale, data_sym), scale=scale)
        return (solver, solver.get_function("nlp_f"), solver.get_function("nlp_grad_f"),
                solver.get_function("nlp_hess_l"))

    def _nlpsol(self, f, options, *, y=None, p=None, scale=None):
        """IPOPT on ``f / scale`` with the Fresnel row; ``f`` an MX expression in ``y`` or
        (compiled engine) the objective callback, called on a fresh ``y``."""
        if y is None:
            y, scale = ca.MX.sym("y", len(self.names)), ca.MX.sym("scale")
            f, p = f(y), scale
        g = ca.mtimes(ca.DM(self.A), y) if self.A.shape[0] else ca.MX(0, 1)
        nlp = {"x": y, "p": p, "f": f / scale, "g": g}
        return ca.nlpsol("fit", "ipopt", nlp, {"ipopt": options, "print_time": False})

    def _p(self, scale: float) -> np.ndarray:
        return np.concatenate([[scale], self._data])

    def evaluate(self, y):
        """Compiled engine: ``(f, grad, hess)`` of the unscaled objective at ``y`` (k,),
        restricted to ``names`` (:meth:`sgdstat.fit.kernel.CompiledObjective.evaluate`)."""
        full = self._fixed_y.copy()
        full[self.index] = np.asarray(y, float).reshape(-1)
        f, g, h = self._compiled.evaluate(full)
        ix = self.index
        return f, g[ix], h[np.ix_(ix, ix)]

    def objective(self, y) -> float:
        """Objective (unscaled) at box coordinates ``y``."""
        if self._compiled is not None:
            return self.evaluate(y)[0]
        return float(self._f(np.asarray(y, float), self._p(1.0)))

    def gradient(self, y) -> np.ndarray:
        """Exact gradient of the (unscaled) objective at ``y``, shape (k,)."""
        if self._compiled is not None:
            return self.evaluate(y)[1]
        return np.asarray(self._grad_f(np.asarray(y, float), self._p(1.0))[1]).reshape(-1)

    def hessian(self, y) -> np.ndarray:
        """Exact Hessian of the (unscaled) objective at ``y``, shape (k, k).

        Symbolic engine: IPOPT's own Hessian-of-the-Lagrangian function (upper triangle)
        with multipliers ``lam_f = 1, lam_g = 0``; the constraints are linear, so this is
        the objective's.
        """
        if self._compiled is not None:
            return self.evaluate(y)[2]
        lam_g = np.zeros(self.A.shape[0])
        upper = np.asarray(ca.densify(self._hess_l(np.asarray(y, float), self._p(1.0), 1.0,
                                                   lam_g)))
        return upper + np.triu(upper, 1).T

    def solve(self, y0, *, scale: float | None = None, lam_x=None, lam_g=None,
              pin: tuple = ()) -> dict:
        """Run IPOPT from ``y0``.

        Parameters
        ----------
        y0 : array_like, shape (len(names),)
            Start in box coordinates (clipped into the box).
        scale : float, optional
            IPOPT minimises ``objective / scale``; default the objective at ``y0`` (so the
            tolerances are relative to the start). A polish passes the scale of the stage
            before it, so that a start that is already optimal is not rescaled to 1.
        lam_x, lam_g : array_like, optional
            Multipliers (in objective units) for a warm start.
        pin : tuple of str, optional
            Constraints held at equality: ``"name>=lo"``, ``"name<=hi"`` (a box bound) or
            ``"F0-F1<=c"`` (see :func:`refine_active`).

        Returns
        -------
        dict
            ``y``, ``objective``, ``status``, ``success``, ``iterations``, ``inf_du``,
            ``kkt_residual``, ``lam_x``, ``lam_g``, ``scale``.
        """
        lbx, ubx, lbg, ubg = self.lbx.copy(), self.ubx.copy(), self.lbg.copy(), self.ubg.copy()
        for item in pin:
            if item == "F0-F1<=c":
                lbg = ubg.copy()
                continue
            name, side = item[:-4], item[-4:]
            j = self.names.index(name)
            if side == ">=lo":
                ubx[j] = lbx[j]
            else:
                lbx[j] = ubx[j]
        y0 = np.clip(np.asarray(y0, float), lbx, ubx)
        if "F0-F1<=c" in pin:
            i0, i1 = self.names.index("F0"), self.names.index("F1")
            y0[i1] = y0[i0] - ubg[0]
        if scale is None:
            f0 = self.objective(y0)
            scale = f0 if f0 > 0 and math.isfinite(f0) else 1.0
        warm = {}
        if lam_x is not None:
            warm["lam_x0"] = np.asarray(lam_x, float) / scale
        if lam_g is not None:
            warm["lam_g0"] = np.asarray(lam_g, float) / scale
        sol = self.solver(x0=y0, p=self._p(scale), lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, **warm)
        st = self.solver.stats()
        y = np.asarray(sol["x"]).reshape(-1)
        lam_x = np.asarray(sol["lam_x"]).reshape(-1) * scale
        lam_g = np.asarray(sol["lam_g"]).reshape(-1) * scale
        grad = self.gradient(y)
        kkt = float(np.max(np.abs(grad + lam_x + self.A.T @ lam_g))) if grad.size else 0.0
        it = st.get("iterations", {})
        inf_du = float(it["inf_du"][-1]) if it and it.get("inf_du") else float("nan")
        return {
            "y": y,
            "objective": float(sol["f"]) * scale,
            "status": str(st["return_status"]),
            "success": _converged(str(st["return_status"]), kkt, scale),
            "iterations": int(st["iter_count"]),
            "inf_du": inf_du,
            "kkt_residual": kkt,
            "lam_x": lam_x,
            "lam_g": lam_g,
            "scale": scale,
        }


# ---------------------------------------------------------------------- starts
def _basis(likelihood: Likelihood, shape: dict):
    """Model columns at a fixed lobe ``shape``: ``f = A @ (rho_d, rho_s, rho_s F0, rho_s F1)``."""
    from sgdstat.models.cook_torrance import diffuse, specular

    L = likelihood
    ang = (L.theta_h, L.theta_d, L.phi_d)

    def spec(F0, F1):
        return specular(L.model, {**shape, "rho_s": 1.0, "F0": F0, "F1": F1}, *ang)

    b5 = spec(0.0, 0.0)                    # (1 - cos)^5 D G / (pi cos_i cos_o)
    b_all = spec(1.0, 0.0)                 # D G / (pi cos_i cos_o)
    b_cos = b5 - spec(0.0, 1.0)            # cos_d D G / (pi cos_i cos_o)
    b_d = diffuse({"rho_d": 1.0}, *ang) * np.ones_like(b5)
    return np.stack([b_d, b5, b_all - b5, -b_cos], axis=1)


def linear_start(likelihood: Likelihood, shape: dict) -> dict:
    """``rho_d, rho_s, F0, F1`` by bounded linear least squares at a fixed lobe ``shape``.

    The model is ``A @ a`` with ``a = (rho_d, rho_s, rho_s F0, rho_s F1)``. Rows are scaled
    by ``sqrt(w_i) T'(y_i)`` (``T`` the likelihood's transform), so the linear residual
    approximates the transformed one. ``rho_d, rho_s, rho_s F0 >= 0``; then
    ``F0 = a_2 / a_1``, ``F1 = a_3 / a_1`` (``F0 = 0.05, F1 = 0`` when ``rho_s = 0``) are
    projected onto the constraints, and ``rho_d, rho_s`` re-solved at that Fresnel.

    Returns
    -------
    dict
        The natural model parameters (``shape`` included).
    """
    L = likelihood
    A = _basis(L, shape)
    y = L.value
    if L.kind == "gaussian_log":
        deriv = L.cos_i / (1.0 + np.maximum(y, 0.0) * L.cos_i)
    else:
        deriv = 1.0 / (3.0 * np.maximum(y, 1e-6 * np.max(y)) ** (2.0 / 3.0))
    s = np.sqrt(L.weight) * deriv
    As, ys = A * s[:, None], y * s
    sol = lsq_linear(As, ys, bounds=([0, 0, 0, -np.inf], [np.inf] * 4), method="bvls")
    a = sol.x
    if a[1] > 1e-12:
        F0, F1 = a[2] / a[1], a[3] / a[1]
    else:
        F0, F1 = 0.05, 0.0
    space = L.space
    trial = space.project({**shape, "rho_d": a[0], "rho_s": a[1], "F0": min(F0, 20.0), "F1": F1,
                           **{n: 1.0 for n in space.noise_names}})
    F0, F1 = float(trial["F0"]), float(trial["F1"])
    cols = np.stack([A[:, 0], A[:, 1] + F0 * A[:, 2] + F1 * A[:, 3]], axis=1)
    rho = lsq_linear(cols * s[:, None], ys, bounds=([0, 0], [np.inf, np.inf]), method="bvls").x
    out = {**shape, "rho_d": float(rho[0]), "rho_s": float(rho[1]), "F0": F0, "F1": F1}
    proj = space.project({**out, **{n: 1.0 for n in space.noise_names}})
    return {n: float(proj[n]) for n in space.model_names}


def start_points(likelihood: Likelihood, grid: dict | None = None) -> list[dict]:
    """The deterministic multi-start design (natural values of all coordinates).

    Parameters
    ----------
    likelihood : Likelihood
        Data the linear solves use (usually the subsample).
    grid : dict, optional
        ``lobe name -> values``; default the model's ``start_grid``
        (:class:`~sgdstat.models.spec.ModelSpec`).

    Returns
    -------
    list of dict
        One natural dict per grid point: model parameters from :func:`linear_start`,
        ``sigma`` = the RMS transformed residual there, ``nu = 5`` (clipped to its bounds).
    """
    L = likelihood
    grid = get_model(L.model).start_grid if grid is None else grid
    keys = list(grid)
    out = []
    for combo in itertools.product(*(grid[k] for k in keys)):
        shape = {k: float(np.clip(v, *L.space.bounds[k])) for k, v in zip(keys, combo, strict=True)}
        nat = linear_start(L, shape)
        nat["sigma"] = max(L.gaussian_sigma(nat), 1e-12)
        if "nu" in L.space.names:
            nat["nu"] = float(np.clip(5.0, *L.space.bounds["nu"]))
        out.append(nat)
    return out


# ------------------------------------------------------------------------ fit
NEAR_ACTIVE = 1e-3
"""Slack (relative to ``max(1, |bound|)``; measured both in IPOPT's box coordinates and in
natural units, see :func:`refine_active`) below which a constraint is tried at equality."""


REJECT_MARGIN = 0.1
"""Relative objective excess above which a pinned re-solve counts as clearly worse (far
beyond the subsample's sampling error, ~1 / sqrt(n)); see :func:`refine_active`."""


def _near_active(problem: IpoptProblem, y, natural: bool) -> list[str]:
    """Constraints with a slack in ``(0, NEAR_ACTIVE * max(1, |bound|)]`` at box point ``y``:
    measured in IPOPT's box coordinates, or (``natural``) in natural units."""
    space = problem.likelihood.space
    if natural:
        full = space.to_box({n: 1.0 for n in space.names})
        full[problem.index] = y
        nat = space.box_to_natural(full)
    pins = []
    for j, n in enumerate(problem.names):
        if natural:
            (lo, hi), x = space.bounds[n], float(nat[n])
        else:
            lo, hi, x = float(problem.lbx[j]), float(problem.ubx[j]), float(y[j])
        for side, slack, b in ((">=lo", x - lo, lo), ("<=hi", hi - x, hi)):
            if math.isfinite(b) and 0 < slack <= NEAR_ACTIVE * max(1.0, abs(b)):
                pins.append(n + side)
    if problem.A.shape[0]:
        c = float(problem.ubg[0])
        slack = c - float(problem.A[0] @ y)
        if 0 < slack <= NEAR_ACTIVE * max(1.0, abs(c)):
            pins.append("F0-F1<=c")
    return pins


def refine_active(problem: IpoptProblem, result: dict) -> dict:
    """Re-solve with nearly active constraints held at equality; keep the lower objective.

    An interior-point solution stays a distance ``~ mu / lambda`` from an active bound,
    and when the bound is active with a zero multiplier (the unconstrained optimum lies
    on it, e.g. noise-free data from a row with ``F0 - F1 = 1``) it converges to it only
    slowly. Bounds and the Fresnel constraint whose slack is below :data:`NEAR_ACTIVE`
    (but not already 0) are pinned and IPOPT re-run from the projected point. Two
    candidate sets are tried: slacks in IPOPT's box coordinates (``log alpha``: a small
    alpha is not near its bound) and in natural units (a lobe narrower than the grid
    only fixes ``rho_s / m**2``, and the objective keeps decreasing towards the roughness
    bound, whatever the distance in ``log m``); the best successful re-solve wins.

    A pin set whose re-solve lost clearly (objective above ``1 + REJECT_MARGIN`` times the
    free one, or failed) is recorded in ``result["rejected_pins"]`` and not re-tried by a
    later stage (:func:`polish`): at full MERL resolution one such re-solve costs
    tens of IPOPT iterations, e.g. an SGD alpha of 3e-4 (within 1e-3 of its bound in
    natural units) pinned at 1e-6 raised the objective 700-fold on the subsample.
    """
    y = result["y"]
    held = list(result.get("pinned", ()))
    rejected = dict(result.get("rejected_pins", {}))
    best = result
    tried = set()
    for natural in (False, True):
        pins = _near_active(problem, y, natural)
        key = tuple(sorted(held + pins))
        if not pins or key in tried or key in rejected:
            continue
        tried.add(key)
        again = problem.solve(y, scale=result["scale"], pin=tuple(held + pins))
        if again["success"] and again["objective"] < best["objective"]:
            again["pinned"] = held + pins
            best = again
        elif not again["success"] or again["objective"] > (1 + REJECT_MARGIN) * best["objective"]:
            rejected[key] = float(again["objective"]) if again["success"] else math.inf
    best["rejected_pins"] = rejected
    return best


def _pins_hold(problem: IpoptProblem, result: dict, pins) -> bool:
    """Whether every pinned constraint's multiplier has the sign of an active constraint.

    CasADi's convention: ``lam < 0`` at an active lower bound, ``> 0`` at an upper one.
    """
    tol = 1e-12 * result["scale"]
    for item in pins:
        if item == "F0-F1<=c":
            lam = float(result["lam_g"][0])
            ok = lam >= -tol
        else:
            lam = float(result["lam_x"][problem.names.index(item[:-4])])
            ok = lam <= tol if item.endswith(">=lo") else lam >= -tol
        if not ok:
            return False
    return True


def polish(problem: IpoptProblem, previous: dict) -> dict:
    """Warm-started solve from a previous stage's result, keeping its pinned constraints.

    The pins of ``previous`` (see :func:`refine_active`) are kept when their multipliers
    still have the sign of an active constraint, otherwise the solve is repeated free;
    then :func:`refine_active` looks for newly near-active constraints (skipping the pin
    sets ``previous`` rejected).
    """
    pins = tuple(previous.get("pinned", ()))
    kw = {"scale": previous["scale"], "lam_x": previous["lam_x"], "lam_g": previous["lam_g"]}
    res = problem.solve(previous["y"], pin=pins, **kw)
    if pins and res["success"] and _pins_hold(problem, res, pins):
        res["pinned"] = list(pins)
    elif pins:
        res = problem.solve(previous["y"], **kw)
    res["rejected_pins"] = dict(previous.get("rejected_pins", {}))
    return refine_active(problem, res)


def _converged(status: str, kkt: float, scale: float) -> bool:
    """IPOPT success or acceptable level; or steps too small at a KKT point.

    ``Search_Direction_Becomes_Too_Small`` with a KKT residual below ``1e-9`` times the
    objective scale happens at exact optima (noise-free data, objective ~1e-30) and
    counts as converged.
    """
    if status in _ACCEPTED:
        return True
    return status == "Search_Direction_Becomes_Too_Small" and kkt <= _KKT_RTOL * scale


def _opt_names(likelihood: Likelihood):
    space = likelihood.space
    return space.names if likelihood.kind == "student_t_cbrt" else space.model_names


def _natural_from(problem: IpoptProblem, y, fixed: dict) -> dict:
    space = problem.likelihood.space
    full = space.to_box({n: fixed.get(n, 1.0) for n in space.names})
    full[problem.index] = y
    nat = space.box_to_natural(full)
    return {n: float(v) for n, v in space.project(nat).items()}


def objective_at(likelihood: Likelihood, model_params: dict, *, ipopt=None,
                 engine: str = "auto") -> tuple[float, dict]:
    """Objective at given model parameters, noise parameters profiled out.

    Gaussian kinds: the objective does not involve ``sigma``; its maximum-likelihood
    value is closed form. Student-t: ``(sigma, nu)`` optimised by IPOPT.

    Returns
    -------
    objective : float
    noise : dict
        The profiled noise parameters.
    """
    L = likelihood
    nat = {n: float(model_params[n]) for n in L.space.model_names}
    sigma = L.gaussian_sigma(nat)
    if L.kind != "student_t_cbrt":
        return float(L.objective(nat)), {"sigma": sigma}
    start = {**nat, "sigma": max(sigma, 1e-12), "nu": float(np.clip(5.0, *L.space.bounds["nu"]))}
    prob = IpoptProblem(L, L.space.noise_names, fixed=start, ipopt=ipopt, engine=engine)
    res = prob.solve(L.space.to_box(start)[prob.index])
    full = _natural_from(prob, res["y"], start)
    return float(res["objective"]), {n: full[n] for n in L.space.noise_names}


def fit_channel(channel_data, model: str, kind: str = DEFAULTS["fit"]["likelihood"], *,
                bounds=None, subsample: int | None = DEFAULTS["fit"]["subsample"],
                intermediate: int | None = 50000, seed: int = 0, grid: dict | None = None,
                n_starts: int = N_STARTS, laplace: bool = True,
                ipopt: dict | None = None, engine: str = DEFAULTS["fit"]["engine"]) -> FitResult:
    """Maximum-likelihood fit of one channel (procedure in the module docstring).

    Parameters
    ----------
    channel_data : ChannelData
        One channel's samples (see :class:`~sgdstat.fit.likelihood.Likelihood`).
    model : str
        A registered model (:mod:`sgdstat.models.registry`).
    kind : {"gaussian_cbrt", "student_t_cbrt", "gaussian_log"}
        Likelihood kind (default the schema's ``fit.likelihood``, :mod:`sgdstat.config`).
    bounds : dict, optional
        Bound overrides (:func:`~sgdstat.fit.transforms.parameter_space`).
    subsample : int or None, optional
        Samples of the stratified multi-start subsample (default the schema's
        ``fit.subsample``, 20000; None or >= n: all samples, no polish).
    intermediate : int or None, optional
        Samples of a second stratified subsample on which the best start is polished
        before all samples (default 50000; skipped when None or not between the two).
    seed : int, optional
        Seed of the subsample.
    grid : dict, optional
        Candidate design override (default the model's ``start_grid``).
    n_starts : int, optional
        IPOPT runs from the best ``n_starts`` candidates (:data:`N_STARTS`).
    laplace : bool, optional
        Compute the Laplace covariance and standard errors (default True).
    ipopt : dict, optional
        IPOPT option overrides (e.g. ``{"tol": 1e-12}``).
    engine : {"auto", "compiled", "symbolic"}, optional
        Objective engine (:data:`sgdstat.fit.cbuild.ENGINES`); recorded in ``extra["engine"]``.

    Returns
    -------
    FitResult
        Also when IPOPT did not converge (``success`` False; a
        :class:`FitConvergenceWarning` is issued).

    Raises
    ------
    FitDataError
        For unusable data (message names material and channel).
    """
    from sgdstat.dataset import subsample as stratified

    t0, cpu0 = time.perf_counter(), time.process_time()
    space = parameter_space(model, kind, bounds)
    full = Likelihood(channel_data, model, kind, space=space)
    if subsample is not None and subsample < full.n:
        sub = Likelihood(stratified(channel_data, subsample, seed=seed), model, kind, space=space)
    else:
        sub = full
    names = _opt_names(full)
    clock = {"setup": time.process_time() - cpu0}
    starts = start_points(sub, grid)
    n_candidates = len(starts)
    ranked = np.argsort([sub.objective(s) for s in starts], kind="stable")
    starts = [starts[i] for i in ranked[:n_starts]]
    clock["candidates"] = time.process_time() - cpu0 - sum(clock.values())
    prob = IpoptProblem(sub, names, ipopt=ipopt, engine=engine)
    runs = [refine_active(prob, prob.solve(space.to_box(s)[prob.index])) for s in starts]
    objs = np.array([r["objective"] if math.isfinite(r["objective"]) else np.inf for r in runs])
    ib = int(np.argmin(objs))
    best = runs[ib]
    tie = RELATIVE_TIE * max(abs(objs[ib]), 1e-300)
    summary = {
        "n_candidates": n_candidates,
        "n_starts": len(runs),
        "n_success": int(sum(r["success"] for r in runs)),
        "n_within_tol": int(np.sum(np.abs(objs - objs[ib]) <= tie)),
        "tol": RELATIVE_TIE,
        "objectives": objs.tolist(),
        "best_start": {k: float(v) for k, v in starts[ib].items()},
    }
    clock["multistart"] = time.process_time() - cpu0 - sum(clock.values())
    final, final_prob = best, prob
    stages = []
    if sub is not full and intermediate is not None and sub.n < intermediate < full.n:
        mid = Likelihood(stratified(channel_data, intermediate, seed=seed), model, kind,
                         space=space)
        stages.append(mid)
    if sub is not full:
        stages.append(full)
    polish_options = {**_POLISH_OPTIONS, **(ipopt or {})}
    for lik in stages:
        final_prob = IpoptProblem(lik, names, ipopt=polish_options, engine=engine)
        final = polish(final_prob, final)
        clock[f"polish_{lik.n}"] = time.process_time() - cpu0 - sum(clock.values())
    nat = _natural_from(final_prob, final["y"], starts[ib])
    y_opt = space.to_box(nat)[final_prob.index]
    objective = final_prob.objective(y_opt)
    w = full.total_weight
    if kind == "student_t_cbrt":
        loglike = -w * objective
    else:
        nat["sigma"] = math.sqrt(max(2.0 * objective, 0.0))
        loglike = (-w * (math.log(nat["sigma"]) + 0.5 * math.log(2 * math.pi) + 0.5)
                   if nat["sigma"] > 0 else math.inf)
    result = FitResult(
        material=str(getattr(channel_data, "material", "") or ""),
        channel=_channel_name(channel_data),
        model=space.model, kind=kind, names=list(space.names), params=nat,
        objective=objective, loglike=loglike, status=final["status"],
        success=final["success"], iterations=final["iterations"], inf_du=final["inf_du"],
        kkt_residual=final["kkt_residual"], wall_time=0.0, n_samples=full.n,
        total_weight=full.total_weight, n_subsample=sub.n, starts=summary,
        active=space.active(nat),
    )
    if laplace:
        from sgdstat.fit.laplace import laplace_approximation, nll_box_derivatives

        deriv = nll_box_derivatives(full, nat, final_prob.gradient(y_opt),
                                    final_prob.hessian(y_opt), objective=objective)
        lap = laplace_approximation(full, nat, box_derivatives=deriv)
        result.z = lap.z.tolist()
        result.covariance = lap.covariance.tolist()
        result.std_errors = dict(zip(space.names, lap.std_errors.tolist(), strict=True))
        result.hessian_pd = lap.positive_definite
        clock["laplace"] = time.process_time() - cpu0 - sum(clock.values())
    result.wall_time = time.perf_counter() - t0
    result.extra["cpu_seconds"] = clock
    result.extra["engine"] = final_prob.engine
    if not result.success:
        warnings.warn(f"{full.label}: IPOPT did not converge ({result.status}); result returned "
                      "with its status", FitConvergenceWarning, stacklevel=2)
    return result


def _channel_name(channel_data) -> str:
    name = getattr(channel_data, "channel_name", None)
    if name is not None:
        return str(name)
    ch = getattr(channel_data, "channel", "")
    return "" if ch is None else str(ch)
