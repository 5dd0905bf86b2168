"""The exact SGD ``G1`` as the target of the fits, for one ``(alpha, p)`` or many draws."""

from __future__ import annotations

import numpy as np

__all__ = ["exact_g1_draws"]


def _check_sgd(alpha, p):
    alpha, p = np.asarray(alpha, dtype=float), np.asarray(p, dtype=float)
    if not (np.all(np.isfinite(alpha)) and np.all(alpha > 0)
            and np.all(np.isfinite(p)) and np.all(p >= 0)):
        raise ValueError("SGD parameters need finite alpha > 0 and p >= 0")


def _exact_g1(theta, alpha, p):
    from sgdstat.models.sgd import sgd_G1

    return sgd_G1(theta, alpha, p)



_INTERP_NODES = (7, 13)
"""Chebyshev-Lobatto nodes per axis of the interpolated exact G1 of many draws, tried in
turn; the nodes are nested (every other node of 13 is one of 7), so the finer grid
reuses the coarser grid's curves."""
_INTERP_CHECKS = 8
"""Draws at which the interpolated exact G1 is checked against the quadrature."""
_INTERP_TOL = 1e-10
"""Largest accepted ``|G1|`` error of the interpolation at the checked draws (the exact
G1's own error is about 1e-14; fitted approximations miss it by 1e-4 to 1e-2)."""
_INTERP_REFINE = 1e-5
"""The finer grid is tried only when the coarser one missed the checks by at most this:
on posterior-sized boxes its error then falls below :data:`_INTERP_TOL` (measured:
``docs/results.md``, "G1 refit"); further off, the
quadrature of every draw costs less. It decides the cost only, never the accuracy."""


def _lobatto(lo: float, hi: float, n: int):
    """Chebyshev-Lobatto nodes on ``[lo, hi]`` and their barycentric weights."""
    j = np.arange(n)
    nodes = 0.5 * (lo + hi) - 0.5 * (hi - lo) * np.cos(np.pi * j / (n - 1))
    weights = (-1.0) ** j * np.where((j == 0) | (j == n - 1), 0.5, 1.0)
    return nodes, weights


def _barycentric(x, nodes, weights):
    """Lagrange basis of ``nodes`` at the points ``x``, shape (x.size, nodes.size)."""
    d = x[:, None] - nodes[None, :]
    hit = d == 0.0
    d = np.where(hit, 1.0, d)
    basis = weights / d
    basis /= basis.sum(axis=1, keepdims=True)
    rows = hit.any(axis=1)
    basis[rows] = hit[rows].astype(float)  # a point on a node takes that node's value
    return basis


def exact_g1_draws(theta, alpha, p) -> np.ndarray:
    """Exact SGD ``G1(theta)`` for many draws of ``(alpha, p)``, shape (n, theta.size).

    Posterior draws fill a small box of ``(ln alpha, p)``, over which ``G1`` is smooth: it
    is interpolated (tensor Chebyshev-Lobatto, :data:`_INTERP_NODES` per axis, one node
    on an axis of zero width) from exact curves at the nodes. The interpolation is
    checked against the quadrature at :data:`_INTERP_CHECKS` draws spread over the box;
    if it misses any by more than :data:`_INTERP_TOL` the finer grid is tried (see
    :data:`_INTERP_REFINE`), and after that every draw is computed exactly. The checked
    draws keep their exact curves.

    Parameters
    ----------
    theta : array_like, shape (m,)
        Angles, radians.
    alpha, p : array_like, shape (n,)
        Draws (``alpha > 0``, ``p >= 0``).

    Returns
    -------
    ndarray, shape (n, m)
    """
    theta = np.asarray(theta, dtype=float)
    alpha, p = np.asarray(alpha, dtype=float), np.asarray(p, dtype=float)
    x = np.stack([np.log(alpha), p])
    spans = [(float(v.min()), float(v.max())) for v in x]
    # checks: the draws at the extremes of each coordinate, then spread by rank
    order = np.argsort(x[0] + 1e-3 * x[1])
    picks = np.unique(np.concatenate([
        [np.argmin(x[0]), np.argmax(x[0]), np.argmin(x[1]), np.argmax(x[1])],
        order[np.linspace(0, alpha.size - 1, _INTERP_CHECKS - 4).astype(int)],
    ]))
    exact, coarser = None, None
    for n_nodes in _INTERP_NODES:
        axes = [_lobatto(lo, hi, n_nodes) if hi > lo else (np.array([lo]), None)
                for lo, hi in spans]
        shape = (axes[0][0].size, axes[1][0].size)
        if alpha.size <= shape[0] * shape[1] + _INTERP_CHECKS:
            break
        la, pp = np.meshgrid(axes[0][0], axes[1][0], indexing="ij")
        grid = np.empty(shape + (theta.size,))
        new = np.ones(shape, dtype=bool)
        if coarser is not None:
            nested = tuple(slice(None) if w is None else slice(None, None, 2) for _, w in axes)
            grid[nested], new[nested] = coarser, False
        grid[new] = _exact_g1(theta[None, :], np.exp(la[new])[:, None], pp[new][:, None])
        bases = [np.ones((alpha.size, 1)) if w is None else _barycentric(v, nodes, w)
                 for v, (nodes, w) in zip(x, axes, strict=True)]
        out = np.einsum("ia,ib,abt->it", bases[0], bases[1], grid)
        if exact is None:
            exact = _exact_g1(theta[None, :], alpha[picks, None], p[picks, None])
        miss = np.max(np.abs(out[picks] - exact))
        if miss <= _INTERP_TOL:
            out[picks] = exact
            return out
        if not miss <= _INTERP_REFINE:
            break
        coarser = grid
    return _exact_g1(theta[None, :], alpha[:, None], p[:, None])

