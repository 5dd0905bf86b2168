"""Array namespaces that let one formula run on NumPy arrays and CasADi symbols.

Every model formula in :mod:`sgdstat.models` takes a keyword ``xp`` and uses only the
names defined by :class:`Namespace` (plus ``+ - * / **`` and comparisons inside
``xp.where``). ``NUMPY`` evaluates float64 arrays with broadcasting; ``CASADI`` builds
CasADi expressions (``SX``/``MX``) so fits get exact gradients and Hessians.

Rules for formulas written against a namespace (see ``STYLE.md``):

* no Python ``if`` on data values: use ``xp.where(cond, a, b)``;
* no in-place updates, no ``np.*`` calls on symbols;
* constants may be Python floats or NumPy arrays (data columns are numeric, parameters
  are symbols).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import casadi as ca
import numpy as np
from scipy import special

__all__ = ["Namespace", "NUMPY", "CASADI", "namespace_for"]


@dataclass(frozen=True)
class Namespace:
    """The whitelist of functions a backend-neutral formula may use.

    Attributes are element-wise functions with NumPy semantics; ``where(c, a, b)`` selects
    element-wise, ``maximum``/``minimum`` are element-wise, ``matvec(A, x)`` is a
    matrix-vector product (``A`` numeric, possibly sparse; ``x`` a column).
    """

    name: str
    exp: Callable[[Any], Any]
    expm1: Callable[[Any], Any]
    log: Callable[[Any], Any]
    log1p: Callable[[Any], Any]
    sqrt: Callable[[Any], Any]
    sin: Callable[[Any], Any]
    cos: Callable[[Any], Any]
    tan: Callable[[Any], Any]
    arctan: Callable[[Any], Any]
    arctan2: Callable[[Any, Any], Any]
    arccos: Callable[[Any], Any]
    tanh: Callable[[Any], Any]
    erf: Callable[[Any], Any]
    abs: Callable[[Any], Any]
    where: Callable[[Any, Any, Any], Any]
    maximum: Callable[[Any, Any], Any]
    minimum: Callable[[Any, Any], Any]
    matvec: Callable[[Any, Any], Any]
    cube_root: Callable[[Any], Any]
    node_sum: Callable[..., Any]
    pi: float = float(np.pi)

    def clip(self, x, lo, hi):
        """Element-wise clip of ``x`` to ``[lo, hi]``."""
        return self.minimum(self.maximum(x, lo), hi)

    def cbrt(self, x):
        """Real cube root, odd-symmetric (defined for negative ``x``)."""
        return self.cube_root(x)


def _np_matvec(a, x):
    return a @ x


def _np_node_sum(nodes, weights, f, *like):
    ndim = max((np.ndim(v) for v in like), default=0)
    values = f(np.asarray(nodes, float).reshape((-1,) + (1,) * ndim))
    return np.tensordot(np.asarray(weights, float), values, axes=1)


def _ca_node_sum(nodes, weights, f, *like):
    return ca.dot(ca.DM(np.asarray(weights, float)), f(ca.DM(np.asarray(nodes, float))))


NUMPY = Namespace(
    name="numpy",
    exp=np.exp,
    expm1=np.expm1,
    log=np.log,
    log1p=np.log1p,
    sqrt=np.sqrt,
    sin=np.sin,
    cos=np.cos,
    tan=np.tan,
    arctan=np.arctan,
    arctan2=np.arctan2,
    arccos=np.arccos,
    tanh=np.tanh,
    erf=special.erf,
    abs=np.abs,
    where=np.where,
    maximum=np.maximum,
    minimum=np.minimum,
    matvec=_np_matvec,
    cube_root=np.cbrt,
    node_sum=_np_node_sum,
)


def _ca_cbrt(x):
    """Real cube root for CasADi (no native cbrt): exp(log|x|/3) with the sign of x."""
    ax = ca.fabs(x)
    r = ca.if_else(ax > 0, ca.exp(ca.log(ca.if_else(ax > 0, ax, 1.0)) / 3.0), 0.0)
    return ca.if_else(x < 0, -r, r)


def _ca_matvec(a, x):
    if not isinstance(a, (ca.DM, ca.SX, ca.MX)):
        a = ca.DM(a) if not hasattr(a, "tocsc") else _sparse_dm(a)
    return ca.mtimes(a, x)


def _sparse_dm(a):
    """Convert a SciPy sparse matrix to a sparse ``casadi.DM`` without densifying."""
    csc = a.tocsc()
    sp = ca.Sparsity(csc.shape[0], csc.shape[1], csc.indptr.tolist(), csc.indices.tolist())
    return ca.DM(sp, csc.data)


CASADI = Namespace(
    name="casadi",
    exp=ca.exp,
    expm1=ca.expm1,
    log=ca.log,
    log1p=ca.log1p,
    sqrt=ca.sqrt,
    sin=ca.sin,
    cos=ca.cos,
    tan=ca.tan,
    arctan=ca.atan,
    arctan2=ca.atan2,
    arccos=ca.acos,
    tanh=ca.tanh,
    erf=ca.erf,
    abs=ca.fabs,
    where=ca.if_else,
    maximum=ca.fmax,
    minimum=ca.fmin,
    matvec=_ca_matvec,
    cube_root=_ca_cbrt,
    node_sum=_ca_node_sum,
)


def namespace_for(*values) -> Namespace:
    """Return ``CASADI`` if any value is a CasADi object, else ``NUMPY``."""
    for v in values:
        if isinstance(v, (ca.SX, ca.MX, ca.DM)):
            return CASADI
    return NUMPY
