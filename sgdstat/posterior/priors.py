"""Explicit, weakly informative, configurable priors for the BRDF and noise parameters.

A :class:`Prior` is a product of independent one-dimensional marginals (one per named
parameter) and, when both ``F0`` and ``F1`` are present, a joint uniform prior on the
Fresnel pair over the polygon of physically admissible values

    F0 in [0, f0_max],   F(0) = F0 - F1 in [f_normal_min, 1],

which implies ``F1 >= F0 - 1 >= -1``: it is the constraint set of the seed's fits
(``F0 >= 0``, ``F1 >= -1``, ``F0 - F1 <= 1``) closed by an upper bound on ``F0`` and a
lower bound on the normal-incidence reflectance ``F(0)`` so that the prior is proper.
The region is a parallelogram of area ``f0_max * (1 - f_normal_min)``; ``F0`` and
``F(0)`` are independent uniforms under it.

Densities are with respect to Lebesgue measure in the *natural* parameters; the sampler
adds the log-Jacobian of the unconstrained transform. Every density is ``-inf`` outside
its support. The defaults (:func:`default_priors`: the model parameters' from their specs,
:func:`sgdstat.models.registry.model_priors`, and :data:`NOISE_PRIORS`) are documented in
``docs/posterior.md``.

Configuration is a mapping ``{name: {"dist": ..., **params}}`` plus an optional
``"fresnel": {"f0_max": ..., "f_normal_min": ...}`` entry, e.g. the ``posterior.priors``
section of ``config/config.yaml``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

__all__ = [
    "NOISE_PRIORS",
    "default_priors",
    "Uniform",
    "LogUniform",
    "HalfNormal",
    "FresnelPolygon",
    "Prior",
    "make_marginal",
]

NOISE_PRIORS: dict[str, dict] = {
    "sigma": {"dist": "loguniform", "low": 1e-4, "high": 10.0},
    "nu": {"dist": "loguniform", "low": 1.0, "high": 100.0},
}
"""Default priors of the likelihoods' noise parameters (see ``docs/posterior.md``)."""


def default_priors() -> dict[str, dict]:
    """The default prior configuration: every registered model parameter's and the noise
    parameters' (see ``docs/posterior.md`` for the reasoning)."""
    from sgdstat.models.registry import model_priors

    return {**model_priors(), **NOISE_PRIORS}


def _as_array(x):
    return np.asarray(x, dtype=float)


@dataclass(frozen=True)
class Uniform:
    """Uniform density on ``[low, high]``."""

    low: float
    high: float

    def __post_init__(self):
        if not self.high > self.low:
            raise ValueError(f"uniform prior needs high > low, got [{self.low}, {self.high}]")

    def log_prob(self, x):
        """Log-density, ``array[...] -> array[...]``, ``-inf`` outside the support."""
        x = _as_array(x)
        inside = (x >= self.low) & (x <= self.high)
        return np.where(inside, -np.log(self.high - self.low), -np.inf)

    def sample(self, rng: np.random.Generator, size: int):
        """``size`` independent draws, ``array[size]``."""
        return rng.uniform(self.low, self.high, size)

    def clip(self, x, margin: float = 0.0):
        """Nearest point of the support shrunk by ``margin * (high - low)`` per end."""
        pad = margin * (self.high - self.low)
        return np.clip(_as_array(x), self.low + pad, self.high - pad)


@dataclass(frozen=True)
class LogUniform:
    """Log-uniform (reciprocal) density ``1 / (x log(high/low))`` on ``[low, high]``."""

    low: float
    high: float

    def __post_init__(self):
        if not (self.low > 0 and self.high > self.low):
            raise ValueError(
                f"log-uniform prior needs 0 < low < high, got [{self.low}, {self.high}]"
            )

    def log_prob(self, x):
        """Log-density, ``array[...] -> array[...]``, ``-inf`` outside the support."""
        x = _as_array(x)
        inside = (x >= self.low) & (x <= self.high)
        safe = np.where(inside, x, 1.0)
        return np.where(inside, -np.log(safe) - np.log(np.log(self.high / self.low)), -np.inf)

    def sample(self, rng: np.random.Generator, size: int):
        """``size`` independent draws, ``array[size]``."""
        return np.exp(rng.uniform(np.log(self.low), np.log(self.high), size))

    def clip(self, x, margin: float = 0.0):
        """Nearest point of the support shrunk by ``margin`` (relative, in log x) per end."""
        pad = margin * np.log(self.high / self.low)
        return np.clip(_as_array(x), self.low * np.exp(pad), self.high * np.exp(-pad))


@dataclass(frozen=True)
class HalfNormal:
    """Half-normal density ``sqrt(2/pi)/scale * exp(-x^2 / (2 scale^2))`` on ``x >= 0``."""

    scale: float

    def __post_init__(self):
        if not self.scale > 0:
            raise ValueError(f"half-normal prior needs scale > 0, got {self.scale}")

    def log_prob(self, x):
        """Log-density, ``array[...] -> array[...]``, ``-inf`` for ``x < 0``."""
        x = _as_array(x)
        lp = 0.5 * np.log(2.0 / np.pi) - np.log(self.scale) - 0.5 * (x / self.scale) ** 2
        return np.where(x >= 0, lp, -np.inf)

    def sample(self, rng: np.random.Generator, size: int):
        """``size`` independent draws, ``array[size]``."""
        return np.abs(rng.normal(0.0, self.scale, size))

    def clip(self, x, margin: float = 0.0):
        """Nearest point of ``[margin * scale, inf)``."""
        return np.maximum(_as_array(x), margin * self.scale)


@dataclass(frozen=True)
class FresnelPolygon:
    """Joint uniform density of ``(F0, F1)``.

    Support: ``0 <= F0 <= f0_max`` and ``f_normal_min <= F0 - F1 <= 1``.
    """

    f0_max: float = 10.0
    f_normal_min: float = -0.1

    def __post_init__(self):
        if not (self.f0_max > 0 and self.f_normal_min < 1):
            raise ValueError("Fresnel prior needs f0_max > 0 and f_normal_min < 1")

    @property
    def area(self) -> float:
        """Area of the admissible parallelogram, ``f0_max * (1 - f_normal_min)``."""
        return self.f0_max * (1.0 - self.f_normal_min)

    def log_prob(self, f0, f1):
        """Joint log-density, ``(array[...], array[...]) -> array[...]``."""
        f0, f1 = _as_array(f0), _as_array(f1)
        with np.errstate(invalid="ignore"):  # inf - inf (a walker far out): NaN, outside
            fn = f0 - f1
        inside = (f0 >= 0) & (f0 <= self.f0_max) & (fn >= self.f_normal_min) & (fn <= 1.0)
        return np.where(inside, -np.log(self.area), -np.inf)

    def sample(self, rng: np.random.Generator, size: int):
        """``size`` joint draws ``(F0, F1)``, two ``array[size]``."""
        f0 = rng.uniform(0.0, self.f0_max, size)
        fn = rng.uniform(self.f_normal_min, 1.0, size)
        return f0, f0 - fn

    def clip(self, f0, f1, margin: float = 0.0):
        """``F0`` and ``F(0) = F0 - F1`` clipped to their ranges, shrunk by ``margin``."""
        p0, pn = margin * self.f0_max, margin * (1.0 - self.f_normal_min)
        f0 = np.clip(_as_array(f0), p0, self.f0_max - p0)
        fn = np.clip(f0 - _as_array(f1), self.f_normal_min + pn, 1.0 - pn)
        return f0, f0 - fn


_MARGINALS = {"uniform": Uniform, "loguniform": LogUniform, "halfnormal": HalfNormal}


def make_marginal(spec: Mapping):
    """Build a one-dimensional prior from ``{"dist": name, **params}``.

    Parameters
    ----------
    spec : mapping
        ``dist`` is one of ``uniform`` (``low``, ``high``), ``loguniform`` (``low``,
        ``high``), ``halfnormal`` (``scale``).

    Returns
    -------
    Uniform, LogUniform or HalfNormal

    Raises
    ------
    ValueError
        For an unknown ``dist`` or invalid parameters.
    """
    spec = dict(spec)
    dist = spec.pop("dist", None)
    if dist not in _MARGINALS:
        raise ValueError(f"unknown prior dist {dist!r}; expected one of {sorted(_MARGINALS)}")
    return _MARGINALS[dist](**{k: float(v) for k, v in spec.items()})


class Prior:
    """Product prior over named natural parameters.

    Parameters
    ----------
    names : sequence of str
        Parameter names in sampler order (model parameters then noise parameters).
    config : mapping, optional
        Overrides of :func:`default_priors`, same layout; entries for names not in
        ``names`` are ignored. A partial entry replaces the whole entry of that name.

    Raises
    ------
    ValueError
        If a name has no prior, or only one of ``F0``/``F1`` is present.
    """

    def __init__(self, names, config: Mapping | None = None):
        merged = {**default_priors(), **(dict(config) if config else {})}
        self.names = tuple(names)
        has_f = ("F0" in self.names, "F1" in self.names)
        if any(has_f) and not all(has_f):
            raise ValueError("F0 and F1 must both be sampled (their prior is joint)")
        self.fresnel = FresnelPolygon(**merged["fresnel"]) if all(has_f) else None
        self.marginals = {}
        for name in self.names:
            if name in ("F0", "F1"):
                continue
            if name not in merged:
                raise ValueError(f"no prior configured for parameter {name!r}")
            self.marginals[name] = make_marginal(merged[name])

    def log_prob(self, natural: Mapping):
        """Joint log prior density.

        Parameters
        ----------
        natural : mapping of str to array[...]
            Natural parameter values, all of one broadcastable shape.

        Returns
        -------
        array[...]
            Log-density, ``-inf`` outside the support.
        """
        total = 0.0
        for name, dist in self.marginals.items():
            total = total + dist.log_prob(natural[name])
        if self.fresnel is not None:
            total = total + self.fresnel.log_prob(natural["F0"], natural["F1"])
        return np.asarray(total, dtype=float)

    def clip(self, natural: Mapping, margin: float = 0.0) -> dict[str, np.ndarray]:
        """Move values onto the support (each marginal clipped; ``F0``, ``F(0)`` clipped).

        Parameters
        ----------
        natural : mapping of str to array[...]
        margin : float, optional
            Relative distance kept from each bound (default 0: the closed support).

        Returns
        -------
        dict of str to array[...]
            Unchanged where already inside (same keys as ``natural``).
        """
        out = {k: _as_array(v) for k, v in natural.items()}
        for name, dist in self.marginals.items():
            out[name] = dist.clip(out[name], margin)
        if self.fresnel is not None:
            out["F0"], out["F1"] = self.fresnel.clip(out["F0"], out["F1"], margin)
        return out

    def sample(self, size: int, seed) -> dict[str, np.ndarray]:
        """Independent prior draws.

        Parameters
        ----------
        size : int
            Number of draws.
        seed : int or numpy.random.Generator
            Seed of the draws.

        Returns
        -------
        dict of str to array[size]
        """
        rng = np.random.default_rng(seed)
        out = {name: dist.sample(rng, size) for name, dist in self.marginals.items()}
        if self.fresnel is not None:
            out["F0"], out["F1"] = self.fresnel.sample(rng, size)
        return {name: out[name] for name in self.names}
