"""Active-set refinement of an IPOPT optimum: near-active bounds are pinned and re-solved
(:func:`refine_active`), and a warm-started polish keeps the pins whose multipliers still
have the sign of an active constraint (:func:`polish`)."""

from __future__ import annotations

import math

from sgdstat.fit.ipopt import IpoptProblem

__all__ = [
    "NEAR_ACTIVE",
    "REJECT_MARGIN",
    "POLISH_OPTIONS",
    "refine_active",
    "polish",
]

POLISH_OPTIONS = {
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

