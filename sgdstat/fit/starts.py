"""The design of starts of a fit: at each lobe shape of the model's ``start_grid`` the
model is linear in ``(rho_d, rho_s, rho_s F0, rho_s F1)``, solved by bounded linear least
squares (:func:`linear_start`); :func:`start_points` gives one start per shape."""

from __future__ import annotations

import itertools

import numpy as np
from scipy.optimize import lsq_linear

from sgdstat.fit.likelihood import Likelihood
from sgdstat.models.registry import get_model

__all__ = [
    "linear_start",
    "start_points",
]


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
