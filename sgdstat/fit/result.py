"""The result of one channel's maximum-likelihood fit (:class:`FitResult`, written by
:meth:`FitResult.to_dict` through :func:`sgdstat.results.to_jsonable`) and the warning of an
unconverged fit."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field

from sgdstat.results.codec import to_jsonable

__all__ = [
    "FitConvergenceWarning",
    "FitResult",
]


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

