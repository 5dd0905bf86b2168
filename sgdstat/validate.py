"""Held-out validation: refit without a block of the MERL grid, predict the block.

The question no convergence diagnostic answers is whether the posterior's uncertainty
means anything on measured data. :func:`validate_material` marks a block of the grid
invalid (a range of one of the Rusinkiewicz angles, :class:`Block`), fits the model and
samples its posterior on the rest exactly as the workflow does
(:func:`sgdstat.pipeline.fit_material`, :func:`sgdstat.pipeline.sample_channel`), and
evaluates, on the held-out samples of each channel:

* ``coverage``: the fraction inside the central ``level`` band of the posterior
  predictive (posterior draws of all parameters, each with its own noise in the
  likelihood's transformed scale, :func:`sgdstat.predictive.predictive_draws`);
* ``plugin_coverage``: the same for the maximum-likelihood fit with its noise alone (the
  band ``T(f_ML) +- z sigma_ML``), which separates the noise model's share from the
  parameter uncertainty's;
* ``rms``, ``rms_fitted``: cube-root RMS of the maximum-likelihood fit on the held-out and
  on the fitted samples.

Blocks are contiguous in one angle, so the held-out samples share the misfit of their
neighbours along the other two: a ``phi_d`` block (along which the misfit of the
stand-ins is nearly constant) tests the noise model and the centring, a ``theta_d``
block the model's interpolation across a range of Fresnel and shadowing angles.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from sgdstat.config import DEFAULTS
from sgdstat.data.reference import CHANNELS

if TYPE_CHECKING:
    import pandas

_log = logging.getLogger(__name__)

__all__ = [
    "AXES",
    "Block",
    "holdout_mask",
    "held_out",
    "channel_coverage",
    "validate_material",
    "validation_table",
]

AXES = ("theta_h", "theta_d", "phi_d")
"""Grid axes a block can span (the Rusinkiewicz angles of the MERL bins)."""


@dataclass(frozen=True)
class Block:
    """A held-out block: the bins whose ``axis`` angle lies in ``[low, high)`` degrees.

    Attributes
    ----------
    axis : {"theta_h", "theta_d", "phi_d"}
    low, high : float
        Degrees (``theta_h`` and ``theta_d`` in [0, 90], ``phi_d`` in [0, 180]).
    """

    axis: str
    low: float
    high: float

    def __post_init__(self):
        if self.axis not in AXES:
            raise ValueError(f"block axis must be one of {AXES}, got {self.axis!r}")
        if not self.low < self.high:
            raise ValueError(f"block {self.axis} [{self.low}, {self.high}) is empty")

    @classmethod
    def from_config(cls, entry: Mapping) -> Block:
        """From ``{"axis": ..., "deg": [low, high]}`` (the ``validate.blocks`` config)."""
        low, high = entry["deg"]
        return cls(str(entry["axis"]), float(low), float(high))

    @property
    def name(self) -> str:
        """File-name label, e.g. ``phi_d_60-90``."""
        return f"{self.axis}_{self.low:g}-{self.high:g}"


def holdout_mask(dims, block: Block) -> np.ndarray:
    """True on the grid cells of ``block``, shape ``dims``."""
    from sgdstat.data.merl_io import bin_angles

    angle = np.degrees(bin_angles(tuple(dims))[AXES.index(block.axis)])
    inside = (angle >= block.low) & (angle < block.high)
    shape = [1, 1, 1]
    shape[AXES.index(block.axis)] = -1
    return np.broadcast_to(inside.reshape(shape), tuple(dims))


def held_out(material, block: Block):
    """The material with the block's samples marked invalid (a new :class:`Material`).

    Raises
    ------
    ValueError
        If the block holds no bin of the material's grid.
    """
    from sgdstat.data.dataset import Material
    from sgdstat.data.merl_io import INVALID_STORED

    mask = holdout_mask(material.dims, block)
    if not mask.any():
        raise ValueError(f"{material.name}: block {block.name} holds no bin of the "
                         f"{'x'.join(map(str, material.dims))} grid")
    values = np.array(material.values)
    values[:, mask] = INVALID_STORED
    return Material(material.name, material.path, material.dims, values)


def channel_coverage(data, model: str, kind: str, draws: Mapping, fit_params: Mapping, *,
                     level: float = DEFAULTS["validate"]["level"],
                     ndraws: int = DEFAULTS["validate"]["draws"], seed: int = 0,
                     chunk: int = 20000) -> dict:
    """Coverage of the held-out samples ``data`` of one channel.

    Parameters
    ----------
    data : sgdstat.data.dataset.ChannelData
        The held-out samples.
    model, kind : str
    draws : mapping of str to array
        Posterior draws (any shape, flattened) of every parameter.
    fit_params : mapping of str to float
        The maximum-likelihood fit on the other samples.
    level : float
        Central band probability.
    ndraws : int
        Posterior draws used (a seeded subset).
    seed : int
    chunk : int
        Samples per evaluation block (memory).

    Returns
    -------
    dict
        ``n, coverage, plugin_coverage, rms`` (module docstring).
    """
    from scipy.stats import norm

    from sgdstat.fit.likelihood import Likelihood
    from sgdstat.predictive import predictive_draws

    if kind == "student_t_cbrt":
        raise ValueError("held-out validation needs a Gaussian likelihood kind")
    rng = np.random.default_rng(seed)
    flat = {k: np.asarray(v, float).reshape(-1) for k, v in draws.items()}
    total = len(next(iter(flat.values())))
    pick = np.sort(rng.choice(total, size=min(ndraws, total), replace=False))
    chosen = {k: v[pick] for k, v in flat.items()}
    like = Likelihood(data, model, kind)
    target = like.target
    residual = np.asarray(like.residuals({k: np.array([float(fit_params[k])])
                                          for k in like.space.names}), float).reshape(-1)
    z = norm.ppf(0.5 + level / 2)
    inside = 0
    for start in range(0, len(data), chunk):
        sl = slice(start, start + chunk)
        pred = predictive_draws(model, kind, chosen, data.theta_h[sl], data.theta_d[sl],
                                data.phi_d[sl], seed=rng)
        lo, hi = np.quantile(pred, [0.5 - level / 2, 0.5 + level / 2], axis=0)
        inside += int(np.sum((target[sl] >= lo) & (target[sl] <= hi)))
    return {
        "n": int(len(data)),
        "coverage": inside / len(data),
        "plugin_coverage": float(np.mean(np.abs(residual) <= z * float(fit_params["sigma"]))),
        "rms": float(np.sqrt(np.mean(residual**2))),
    }


def validate_material(material, blocks: Sequence[Block], *,
                      model: str = DEFAULTS["posterior"]["model"],
                      data: Mapping | None = None, fit: Mapping | None = None,
                      posterior: Mapping | None = None, seeds: Sequence[int] = (0, 0, 0),
                      level: float = DEFAULTS["validate"]["level"],
                      ndraws: int = DEFAULTS["validate"]["draws"], seed: int = 0,
                      channels: Sequence[str] = CHANNELS) -> dict:
    """Held-out validation of one material (module docstring).

    Parameters
    ----------
    material : sgdstat.data.dataset.Material
    blocks : sequence of Block
    model : str
        The posterior's model.
    data, fit, posterior : mapping, optional
        The config sections (cuts; fit settings, missing keys from the schema's ``fit``
        defaults; posterior settings).
    seeds : sequence of int
        Posterior seed per channel (the workflow's).
    level, ndraws, seed
        As for :func:`channel_coverage` (defaults of ``model``, ``level`` and ``ndraws``:
        the schema's).
    channels : sequence of str

    Logs a line per block and channel at INFO.

    Returns
    -------
    dict
        ``{"material", "model", "level", "blocks": [{"block", "axis", "deg",
        "channels": {channel: {..., "converged", "exact", "n_fitted", "rms_fitted"}}}]}``.
    """
    from sgdstat.data.dataset import channel_kwargs
    from sgdstat.pipeline import fit_material, sample_channel
    from sgdstat.results import FitFile

    fit = {**DEFAULTS["fit"], **(fit or {})}
    cuts = channel_kwargs(data or {})
    out = {"material": material.name, "model": model, "level": level, "blocks": []}
    for block in blocks:
        rest = held_out(material, block)
        _log.info("%s: block %s held out, fitting %s", material.name, block.name, model)
        fitted = fit_material(rest, model, data=data, kind=fit["likelihood"],
                              subsample=int(fit["subsample"]), seed=int(fit["seed"]),
                              channels=channels, engine=fit["engine"])
        fitted = FitFile.of(fitted)
        rows = {}
        for channel, channel_seed in zip(channels, seeds, strict=True):
            result = sample_channel(rest, fitted, channel, data=data, posterior=posterior,
                                    seed=int(channel_seed))
            entry = fitted.entry(channel)
            mask = holdout_mask(material.dims, block)
            full = material.channel(channel, **cuts)
            cells = mask[full.i, full.j, full.k]
            if not cells.any():
                raise ValueError(f"{material.name} {channel}: no valid sample of block "
                                 f"{block.name} inside the cuts")
            row = channel_coverage(full.take(np.flatnonzero(cells)), model, fitted.kind,
                                   result.draws, fitted.params(channel), level=level,
                                   ndraws=ndraws, seed=seed)
            row.update(converged=bool(result.diagnostics.converged),
                       exact=bool(result.exactness.passed), n_fitted=int(entry["n_samples"]),
                       rms_fitted=float(math.sqrt(2.0 * entry["objective"]))
                       if fitted["kind"] != "student_t_cbrt" else float("nan"))
            _log.info("%s %s %s: coverage %.3f (fit's noise band %.3f) of %d held-out samples",
                      material.name, channel, block.name, row["coverage"],
                      row["plugin_coverage"], row["n"])
            rows[channel] = row
        out["blocks"].append({"block": block.name, "axis": block.axis,
                              "deg": [block.low, block.high], "channels": rows})
    return out


def validation_table(results) -> "pandas.DataFrame":
    """One row per material, block and channel of :func:`validate_material` outputs.

    Parameters
    ----------
    results : iterable of dict

    Returns
    -------
    pandas.DataFrame
        ``material, block, channel, n, coverage, plugin_coverage, rms, rms_fitted,
        converged, exact``.
    """
    import pandas as pd

    rows = []
    for result in results:
        for block in result["blocks"]:
            for channel, row in block["channels"].items():
                rows.append({"material": result["material"], "block": block["block"],
                             "channel": channel, **{k: row[k] for k in (
                                 "n", "coverage", "plugin_coverage", "rms", "rms_fitted",
                                 "converged", "exact")}})
    return pd.DataFrame(rows)
