"""Parameter spaces: natural parameters, IPOPT box coordinates, unconstrained coordinates.

Three coordinate systems are used for one (model, likelihood kind):

natural
    The physical parameters as the models take them (``rho_d, rho_s, alpha, p, F0, F1``
    for SGD, ``m`` instead of ``alpha, p`` for Beckmann, ``alpha`` for GGX) followed by
    the noise parameters of the likelihood (``sigma``; ``sigma, nu`` for Student-t).
box (``y``)
    The coordinates IPOPT optimises in: ``log x`` for the scale parameters
    (:attr:`ParameterSpace.log_scale`: the model's, e.g. ``alpha`` or ``m``, and ``sigma``,
    ``nu``), ``x`` itself for the others. Bounds are box constraints on
    ``y``; ``F0 - F1 <= F0_minus_F1_max`` is one linear inequality on ``y``.
unconstrained (``z``)
    ``R^d``, used by the Laplace approximation and the posterior sampler. Per parameter
    with bounds ``(lo, hi)``:

    * ``lo`` finite, ``hi = inf``:  ``x = lo + exp(z)``;
    * both finite, linear scale:    ``x = lo + (hi - lo) s(z)``, ``s`` the logistic function;
    * both finite, log scale:       ``log x = log lo + (log hi - log lo) s(z)``;
    * both infinite:                ``x = z``;
    * ``F1`` when the Fresnel constraint is on: ``F1 = F0 - c + exp(z)`` with
      ``c = F0_minus_F1_max``, so that ``F0 - F1 <= c`` holds for every ``z``. This needs
      the box of ``F1`` to be implied (``F1_lo <= F0_lo - c``, ``F1_hi = inf``), which holds
      for the defaults (``F0 >= 0``, ``F1 >= -1``, ``c = 1``).

    The Jacobian ``d natural / d z`` is lower triangular (``F1`` depends on ``z_F0``), so
    ``log |det|`` is the sum of the diagonal terms.

Bounds on the boundary. A fit can end on a bound (``rho_s = 0``, ``p = 0``,
``F0 - F1 = 1`` occur in the published table), where ``z`` would be infinite.
:meth:`ParameterSpace.to_unconstrained` first moves such a value into the interior: the
offset from a one-sided bound (``x - lo``, or ``F1 - (F0 - c)``) is raised to at least
``margin`` (natural units, default ``1e-9``), and the fraction ``s`` of a two-sided bound
is clipped to ``[margin, 1 - margin]``. The point moves by at most ``margin`` in those
units; the documented consequence for the Laplace approximation is in
:mod:`sgdstat.fit.laplace`.

Default bounds (:func:`default_bounds`; any of them can be overridden by the ``bounds`` dict
of :func:`parameter_space`): the model's, from its spec (:mod:`sgdstat.models.registry`:
``rho_d, rho_s >= 0``; ``alpha``, ``m`` in ``[1e-6, 2]``; ``p`` in ``[0, 4]``; ``F0 >= 0``;
``F1 >= -1``; ``F0 - F1 <= 1``), and the noise parameters' (:data:`NOISE_BOUNDS`:
``sigma > 0``; ``nu`` in ``[0.1, 1000]``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sgdstat.backend import NUMPY
from sgdstat.config import DEFAULTS
from sgdstat.models.registry import MODELS, get_model
from sgdstat.models.spec import SHARED_BOUNDS

__all__ = [
    "NOISE_PARAMS",
    "NOISE_BOUNDS",
    "NOISE_LOG_SCALE",
    "default_bounds",
    "ParameterSpace",
    "parameter_space",
]

NOISE_PARAMS = {
    "gaussian_cbrt": ("sigma",),
    "student_t_cbrt": ("sigma", "nu"),
    "gaussian_log": ("sigma",),
}
"""Noise parameter names per likelihood kind (appended after the model parameters)."""

NOISE_BOUNDS = {"sigma": (0.0, math.inf), "nu": (0.1, 1000.0)}
"""Bounds of the noise parameters, natural units."""

NOISE_LOG_SCALE = frozenset({"sigma", "nu"})
"""Noise parameters that IPOPT sees as ``log x``."""


def default_bounds(model: str) -> dict:
    """Default bounds of a model's and the noise parameters, natural units, and
    ``"F0_minus_F1_max"`` (the Fresnel constraint; None drops it)."""
    return {**SHARED_BOUNDS, **get_model(model).bounds, **NOISE_BOUNDS}


def _softplus(x, xp):
    """``log(1 + exp(x))`` without overflow."""
    return xp.maximum(x, 0.0) + xp.log1p(xp.exp(-xp.abs(x)))


def _sigmoid(x, xp):
    """Logistic function ``1 / (1 + exp(-x))`` without overflow."""
    return xp.exp(-_softplus(-x, xp))


@dataclass(frozen=True)
class ParameterSpace:
    """Coordinates of one (model, likelihood kind); build it with :func:`parameter_space`.

    Attributes
    ----------
    model : str
        A registered model name (:mod:`sgdstat.models.registry`).
    kind : str
        Likelihood kind (a key of :data:`NOISE_PARAMS`).
    names : tuple of str
        Natural parameter names, model parameters then noise parameters; ``d = len(names)``.
    bounds : dict
        ``name -> (lo, hi)`` in natural units, plus ``"F0_minus_F1_max"`` (float or None).
    log_scale : frozenset of str
        The names that the box coordinates hold as ``log x``.
    margin : float
        Interior margin used by :meth:`to_unconstrained` (see the module docstring).
    """

    model: str
    kind: str
    names: tuple[str, ...]
    bounds: dict = field(repr=False)
    log_scale: frozenset = field(repr=False)
    margin: float = 1e-9

    # ------------------------------------------------------------------ helpers
    @property
    def ndim(self) -> int:
        """Number of coordinates ``d``."""
        return len(self.names)

    @property
    def model_names(self) -> tuple[str, ...]:
        """The model (non-noise) parameter names."""
        return get_model(self.model).param_names

    @property
    def noise_names(self) -> tuple[str, ...]:
        """The noise parameter names."""
        return NOISE_PARAMS[self.kind]

    @property
    def fresnel_max(self):
        """The constant ``c`` of ``F0 - F1 <= c``, or None when the constraint is off."""
        return self.bounds.get("F0_minus_F1_max")

    def _f1_coupled(self, name: str) -> bool:
        return name == "F1" and self.fresnel_max is not None

    # --------------------------------------------------------------- box (IPOPT)
    def box_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds of the box coordinates ``y``, each shape (d,)."""
        lo = np.empty(self.ndim)
        hi = np.empty(self.ndim)
        for j, n in enumerate(self.names):
            a, b = self.bounds[n]
            if n in self.log_scale:
                lo[j] = math.log(a) if a > 0 else -math.inf
                hi[j] = math.log(b) if b < math.inf else math.inf
            else:
                lo[j], hi[j] = a, b
        return lo, hi

    def linear_constraint(self):
        """The Fresnel constraint as ``(row, upper)`` with ``row @ y <= upper``, or None.

        ``row`` has shape (d,) with ``+1`` at ``F0`` and ``-1`` at ``F1``.
        """
        if self.fresnel_max is None:
            return None
        row = np.zeros(self.ndim)
        row[self.names.index("F0")] = 1.0
        row[self.names.index("F1")] = -1.0
        return row, float(self.fresnel_max)

    def active(self, natural: dict, rtol: float = 1e-7) -> list[str]:
        """The bounds and constraints a point (one value per name) lies on.

        Returns
        -------
        list of str
            ``"<name>>=lo"``, ``"<name><=hi"`` and ``"F0-F1<=c"``, for those within
            ``rtol`` (relative, at least absolute ``rtol``) of equality.
        """
        out = []
        for n in self.names:
            lo, hi = self.bounds[n]
            x = float(np.asarray(natural[n]).reshape(-1)[0])
            if math.isfinite(lo) and x - lo <= rtol * max(1.0, abs(lo)):
                out.append(f"{n}>=lo")
            if math.isfinite(hi) and hi - x <= rtol * max(1.0, abs(hi)):
                out.append(f"{n}<=hi")
        c = self.fresnel_max
        if c is not None:
            gap = c - float(np.asarray(natural["F0"]).reshape(-1)[0]) \
                + float(np.asarray(natural["F1"]).reshape(-1)[0])
            if gap <= rtol * max(1.0, abs(c)):
                out.append("F0-F1<=c")
        return out

    def constraint_rows(self, active) -> np.ndarray:
        """Normals in box coordinates of the constraints named by :meth:`active`,
        shape (len(active), d)."""
        rows = np.zeros((len(active), self.ndim))
        for r, name in enumerate(active):
            if name == "F0-F1<=c":
                rows[r] = self.linear_constraint()[0]
            else:
                rows[r, self.names.index(name.split(">=")[0].split("<=")[0])] = 1.0
        return rows

    def to_box(self, natural: dict) -> np.ndarray:
        """Natural values -> box coordinates ``y``, shape (..., d) (no clipping)."""
        cols = []
        for n in self.names:
            v = np.asarray(natural[n], dtype=float)
            cols.append(np.log(v) if n in self.log_scale else v)
        return np.stack(np.broadcast_arrays(*cols), axis=-1)

    def box_to_natural(self, y, *, xp=NUMPY) -> dict:
        """Box coordinates ``y`` ((..., d) array or CasADi column) -> natural dict."""
        out = {}
        for j, n in enumerate(self.names):
            v = _component(y, j, xp)
            out[n] = xp.exp(v) if n in self.log_scale else v
        return out

    def project(self, natural: dict) -> dict:
        """Clip natural values onto the feasible set (box, then the Fresnel constraint).

        Removes the small bound violations an interior-point solver leaves behind.
        """
        out = {}
        for n in self.names:
            a, b = self.bounds[n]
            out[n] = np.clip(np.asarray(natural[n], dtype=float), a, b)
        if self.fresnel_max is not None:
            out["F1"] = np.maximum(out["F1"], out["F0"] - self.fresnel_max)
        return out

    # ------------------------------------------------------ unconstrained (z)
    def to_unconstrained(self, natural: dict) -> np.ndarray:
        """Natural values -> unconstrained ``z``, shape (..., d).

        Values on or outside a bound are first moved ``margin`` into the interior (see the
        module docstring), so the result is always finite.

        Parameters
        ----------
        natural : dict
            ``name -> float or array``; arrays broadcast to a common shape (...).
        """
        eps = self.margin
        vals = {n: np.asarray(natural[n], dtype=float) for n in self.names}
        cols = []
        for n in self.names:
            x = vals[n]
            a, b = self.bounds[n]
            if self._f1_coupled(n):
                slack = x - (vals["F0"] - self.fresnel_max)
                cols.append(np.log(np.maximum(slack, eps)))
            elif math.isfinite(a) and math.isfinite(b):
                if n in self.log_scale:
                    u = (np.log(x) - math.log(a)) / (math.log(b) - math.log(a))
                else:
                    u = (x - a) / (b - a)
                u = np.clip(u, eps, 1.0 - eps)
                cols.append(np.log(u) - np.log1p(-u))
            elif math.isfinite(a):
                cols.append(np.log(np.maximum(x - a, eps)))
            elif math.isfinite(b):
                cols.append(np.log(np.maximum(b - x, eps)))
            else:
                cols.append(x)
        return np.stack(np.broadcast_arrays(*cols), axis=-1)

    def to_natural(self, z, *, xp=NUMPY) -> dict:
        """Unconstrained ``z`` -> natural parameters.

        Parameters
        ----------
        z : array_like, shape (..., d), or CasADi column (d, 1)
        xp : Namespace
            ``NUMPY`` for arrays, ``CASADI`` for symbols.

        Returns
        -------
        dict
            ``name -> array of shape (...)`` (or CasADi scalar expression).
        """
        out = {}
        for j, n in enumerate(self.names):
            zj = _component(z, j, xp)
            a, b = self.bounds[n]
            if self._f1_coupled(n):
                out[n] = out["F0"] - self.fresnel_max + xp.exp(zj)
            elif math.isfinite(a) and math.isfinite(b):
                s = _sigmoid(zj, xp)
                if n in self.log_scale:
                    la, lb = math.log(a), math.log(b)
                    out[n] = xp.exp(la + (lb - la) * s)
                else:
                    out[n] = a + (b - a) * s
            elif math.isfinite(a):
                out[n] = a + xp.exp(zj)
            elif math.isfinite(b):
                out[n] = b - xp.exp(zj)
            else:
                out[n] = zj
        return out

    def log_jacobian(self, z, *, xp=NUMPY):
        """``log |det d natural / d z|``, shape (...) (or a CasADi scalar)."""
        total = 0.0
        for j, n in enumerate(self.names):
            zj = _component(z, j, xp)
            a, b = self.bounds[n]
            if self._f1_coupled(n) or math.isfinite(a) != math.isfinite(b):
                term = zj
            elif math.isfinite(a):
                log_s_1ms = -_softplus(-zj, xp) - _softplus(zj, xp)
                if n in self.log_scale:
                    la, lb = math.log(a), math.log(b)
                    s = _sigmoid(zj, xp)
                    term = la + (lb - la) * s + math.log(lb - la) + log_s_1ms
                else:
                    term = math.log(b - a) + log_s_1ms
            else:
                term = 0.0 * zj
            total = total + term
        return total

    def dnatural_dz(self, z) -> np.ndarray:
        """Jacobian ``d natural / d z`` at one point, shape (d, d) (NumPy, analytic).

        Row ``i`` is natural parameter ``names[i]``, column ``j`` is ``z_j``.
        """
        z = np.asarray(z, dtype=float)
        nat = self.to_natural(z)
        jac = np.zeros((self.ndim, self.ndim))
        for j, n in enumerate(self.names):
            a, b = self.bounds[n]
            x = float(nat[n])
            if self._f1_coupled(n):
                jac[j, j] = math.exp(z[j])
                f0 = self.names.index("F0")
                jac[j, :] += jac[f0, :] * (np.arange(self.ndim) != j)
            elif math.isfinite(a) and math.isfinite(b):
                s = 1.0 / (1.0 + math.exp(-z[j]))
                ds = s * (1.0 - s)
                if n in self.log_scale:
                    jac[j, j] = x * (math.log(b) - math.log(a)) * ds
                else:
                    jac[j, j] = (b - a) * ds
            elif math.isfinite(a):
                jac[j, j] = x - a
            elif math.isfinite(b):
                jac[j, j] = x - b
            else:
                jac[j, j] = 1.0
        return jac


def _component(v, j, xp):
    """Coordinate ``j`` of ``v``: last axis of a NumPy array, row ``j`` of a CasADi column."""
    if xp is NUMPY:
        return np.asarray(v, dtype=float)[..., j]
    return v[j]


def parameter_space(model: str, kind: str = DEFAULTS["fit"]["likelihood"],
                    bounds: dict | None = None, *, margin: float = 1e-9) -> ParameterSpace:
    """Build the :class:`ParameterSpace` of a model and likelihood kind.

    Parameters
    ----------
    model : str
        A registered model (:mod:`sgdstat.models.registry`).
    kind : {"gaussian_cbrt", "student_t_cbrt", "gaussian_log"}
    bounds : dict, optional
        Overrides of :func:`default_bounds` (``name -> (lo, hi)``, natural units;
        ``"F0_minus_F1_max" -> float or None``); names of other models' parameters are
        accepted and ignored.
    margin : float, optional
        Interior margin of :meth:`ParameterSpace.to_unconstrained`.

    Raises
    ------
    ValueError
        For an unknown model, kind or bound name, an empty interval, a non-positive lower
        bound of a log-scale parameter with a finite upper bound, or an ``F1`` box that the
        Fresnel constraint does not imply (see the module docstring).
    """
    spec = get_model(model)
    if kind not in NOISE_PARAMS:
        raise ValueError(
            f"unknown likelihood kind {kind!r}; expected one of {sorted(NOISE_PARAMS)}")
    names = spec.param_names + NOISE_PARAMS[kind]
    log_scale = (spec.log_scale | NOISE_LOG_SCALE) & set(names)
    merged = default_bounds(spec.name)
    known = {*merged, *(n for other in MODELS.values() for n in other.bounds)}
    for key, val in (bounds or {}).items():
        if key not in known:
            raise ValueError(f"unknown bound {key!r}; expected one of {sorted(known)}")
        merged[key] = val if key == "F0_minus_F1_max" else (float(val[0]), float(val[1]))
    kept = {n: merged[n] for n in names}
    kept["F0_minus_F1_max"] = merged["F0_minus_F1_max"]
    for n in names:
        a, b = kept[n]
        if not a < b:
            raise ValueError(f"empty interval for {n}: ({a}, {b})")
        if n in log_scale and a < 0:
            raise ValueError(f"{n} is a log-scale parameter; its lower bound must be >= 0")
        if n in log_scale and a == 0 and math.isfinite(b):
            raise ValueError(f"{n}: a finite upper bound needs a positive lower bound")
    c = kept["F0_minus_F1_max"]
    if c is not None:
        f0_lo = kept["F0"][0]
        f1_lo, f1_hi = kept["F1"]
        if not (f1_lo <= f0_lo - c and math.isinf(f1_hi)):
            raise ValueError(
                "with F0 - F1 <= c the F1 box must be implied: need F1_lo <= F0_lo - c and "
                f"F1_hi = inf, got F1 in ({f1_lo}, {f1_hi}), F0_lo = {f0_lo}, c = {c}")
    return ParameterSpace(model=spec.name, kind=kind, names=names, bounds=kept,
                          log_scale=log_scale, margin=margin)
