"""The IPOPT problem of one channel's fit (:class:`IpoptProblem`).

The NLP is posed in the box coordinates ``y`` of :class:`~sgdstat.fit.transforms.ParameterSpace`
(``log alpha``, ``log m``; the rest linear), the bounds are IPOPT box constraints and
``F0 - F1 <= 1`` one linear constraint. The objective is
:meth:`~sgdstat.fit.likelihood.Likelihood.objective` divided by its value at the start (so
IPOPT's tolerances are relative); the gradient and Hessian are exact, from generated C
(the ``"compiled"`` engine, :mod:`sgdstat.fit.kernel`, handed to IPOPT as a CasADi
callback) or from CasADi AD of one vectorised MX expression (``"symbolic"``), see
:data:`sgdstat.fit.cbuild.ENGINES`. Solvers are cached by model, kind, options and sample
geometry (the last few kept).
"""

from __future__ import annotations

import hashlib
import math
import weakref

import casadi as ca
import numpy as np

from sgdstat.backend import CASADI
from sgdstat.fit.likelihood import Likelihood

__all__ = [
    "compiled_objective",
    "IpoptProblem",
]

_ACCEPTED = {"Solve_Succeeded", "Solved_To_Acceptable_Level"}
_KKT_RTOL = 1e-9

_IPOPT_DEFAULTS = {
    "tol": 1e-10,
    "acceptable_tol": 1e-7,
    "max_iter": 300,
    "mu_strategy": "adaptive",
    "print_level": 0,
    "sb": "yes",
}

_SOLVERS: dict = {}
_CACHE_SIZE = 6


def _geometry_key(likelihood: Likelihood) -> str:
    """Digest of the sample geometry (angles, ``cos_i``) and of the model and kind."""
    h = hashlib.sha1()
    for col in (likelihood.theta_h, likelihood.theta_d, likelihood.phi_d, likelihood.cos_i):
        h.update(np.ascontiguousarray(col).tobytes())
    return h.hexdigest()


def compiled_objective(likelihood: Likelihood, engine: str):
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
        self._compiled = compiled_objective(likelihood, engine)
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


def _converged(status: str, kkt: float, scale: float) -> bool:
    """IPOPT success or acceptable level; or steps too small at a KKT point.

    ``Search_Direction_Becomes_Too_Small`` with a KKT residual below ``1e-9`` times the
    objective scale happens at exact optima (noise-free data, objective ~1e-30) and
    counts as converged.
    """
    if status in _ACCEPTED:
        return True
    return status == "Search_Direction_Becomes_Too_Small" and kkt <= _KKT_RTOL * scale

