"""Reductions of a channel's samples that keep a likelihood's scale: a stratified subsample
and averages over a coarser grid.

Both set ``count`` (how many raw samples a reduced sample stands for; see
:mod:`sgdstat.data.dataset`), so ``sum(count * weight * term)`` over the reduced data
estimates the sum over all raw samples.
"""

from __future__ import annotations

import numpy as np

from sgdstat.data.dataset import ChannelData
from sgdstat.geometry import cos_theta_io

__all__ = ["subsample", "bin_average"]


def subsample(data: ChannelData, n: int, *, seed: int) -> ChannelData:
    """Deterministic stratified subsample of ``n`` samples that keeps the specular peak.

    The strata are the ``theta_h`` bins (index ``i``). Every stratum present keeps at least
    one sample, and the ``n`` samples are spread as evenly as the strata allow
    ("water-filling": a stratum keeps ``min(N_b, q)`` samples, ``q`` as large as fits in
    ``n``; leftovers go to the lowest ``theta_h`` strata first). MERL's ``theta_h`` bins are
    quadratically refined near 0, so the specular peak lives in the first few, narrow,
    bins; a uniform random subsample can miss or thin them by chance, this one cannot.
    Strata that the horizon or the cuts have partly emptied (large ``theta_h``) keep a
    larger share than under proportional allocation. Within a stratum the samples are
    drawn without replacement with ``numpy.random.default_rng(seed)`` and kept in their
    original order.

    Parameters
    ----------
    data : ChannelData
    n : int
        Number of samples to keep; at least the number of strata. If ``n >= len(data)``
        the data are returned unchanged.
    seed : int
        Seed of the generator; the same seed gives the same subsample.

    Returns
    -------
    ChannelData
        Each kept sample's ``count`` is multiplied by ``(sum of count in its stratum) /
        (sum of count kept in its stratum)``, so ``n_raw`` is preserved per stratum.

    Raises
    ------
    ValueError
        If ``n`` is smaller than the number of ``theta_h`` strata.
    """
    if n >= len(data):
        return data
    strata, inverse, sizes = np.unique(data.i, return_inverse=True, return_counts=True)
    if n < strata.size:
        raise ValueError(
            f"cannot keep every theta_h bin: n = {n} is less than the {strata.size} strata"
        )
    # largest q with sum(min(sizes, q)) <= n, then leftovers to the lowest strata
    q = 1
    hi = int(sizes.max())
    while q < hi:
        mid = (q + hi + 1) // 2
        if np.minimum(sizes, mid).sum() <= n:
            q = mid
        else:
            hi = mid - 1
    alloc = np.minimum(sizes, q)
    room = np.flatnonzero(alloc < sizes)
    alloc[room[: n - int(alloc.sum())]] += 1

    rng = np.random.default_rng(seed)
    order = np.argsort(inverse, kind="stable")
    starts = np.concatenate([[0], np.cumsum(sizes)])
    picked = []
    for b in range(strata.size):
        members = order[starts[b] : starts[b + 1]]
        picked.append(np.sort(rng.choice(members, size=int(alloc[b]), replace=False)))
    index = np.sort(np.concatenate(picked))

    total = np.bincount(inverse, weights=data.count, minlength=strata.size)
    kept = np.bincount(inverse[index], weights=data.count[index], minlength=strata.size)
    count = data.count[index] * (total / kept)[inverse[index]]
    return data.take(index, count=count)


def bin_average(data: ChannelData, factors: tuple[int, int, int]) -> ChannelData:
    """Average the samples onto a coarser grid, merging ``factors`` bins per axis.

    Coarse bin ``(I, J, K) = (i // f_h, j // f_d, k // f_p)`` (the last coarse bin of an
    axis may be partial). Within a coarse bin the value and the three angles are averaged
    with weights ``count * weight`` (for ``"solid_angle"`` weights: the integral mean over
    the cell), ``cos_i``/``cos_o`` are recomputed from the mean angles, ``count`` is the
    sum of counts and ``weight`` is the mean weight per raw sample, so ``count * weight``
    is the total weight of the merged samples. Evaluating a model at the mean angles
    approximates its cell average to second order in the cell size.

    Parameters
    ----------
    data : ChannelData
    factors : tuple of int
        ``(f_h, f_d, f_p)``, each >= 1.

    Returns
    -------
    ChannelData
        On the grid ``dims = ceil(data.dims / factors)``, one sample per occupied coarse
        bin, in C order of ``(I, J, K)``.
    """
    factors = tuple(int(f) for f in factors)
    if len(factors) != 3 or min(factors) < 1:
        raise ValueError(f"factors must be three integers >= 1, got {factors}")
    dims = tuple(-(-d // f) for d, f in zip(data.dims, factors, strict=True))
    big_i, big_j, big_k = data.i // factors[0], data.j // factors[1], data.k // factors[2]
    flat = np.ravel_multi_index((big_i, big_j, big_k), dims)
    cells, inverse = np.unique(flat, return_inverse=True)
    w = data.count * data.weight
    sum_w = np.bincount(inverse, weights=w)

    def mean(col):
        return np.bincount(inverse, weights=w * col) / sum_w

    count = np.bincount(inverse, weights=data.count)
    th, td, pd = mean(data.theta_h), mean(data.theta_d), mean(data.phi_d)
    cos_i, cos_o = cos_theta_io(th, td, pd)
    ci, cj, ck = np.unravel_index(cells, dims)
    return ChannelData(
        material=data.material,
        channel=data.channel,
        dims=dims,
        theta_h=th,
        theta_d=td,
        phi_d=pd,
        cos_i=cos_i,
        cos_o=cos_o,
        value=mean(data.value),
        weight=sum_w / count,
        count=count,
        i=ci.astype(np.int64),
        j=cj.astype(np.int64),
        k=ck.astype(np.int64),
    )
