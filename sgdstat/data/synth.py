"""Synthetic MERL-format data: a Cook-Torrance model on a MERL grid, with known noise.

The noise-free table is :func:`sgdstat.models.cook_torrance.brdf` at the bin angles of
:func:`sgdstat.data.merl_io.bin_angles`. Observed values (:meth:`NoiseModel.simulate`) are

    cbrt(obs) = cbrt(model) + eps + g     ("gaussian-cbrt": the default likelihood's noise)
    ln(1 + obs cos_i) = ln(1 + model cos_i) + eps + g
                                          ("gaussian-log": the gaussian_log likelihood's)
    obs = model * exp(eps + g)            ("lognormal", "student-t": multiplicative noise)

* ``eps`` - independent per sample: ``sigma * N(0, 1)`` (``"gaussian-cbrt"``, in cube-root
  units, sr^-1/3; ``"gaussian-log"``, in the units of the log transform of
  :func:`sgdstat.data.scales.transform`; ``"lognormal"``, so ``log obs`` is normal
  around ``log model``),
  ``sigma * t_dof`` (``"student-t"``; ``sigma`` is the scale, the standard deviation is
  ``sigma * sqrt(dof / (dof - 2))``) or 0 (``"none"``);
* ``g`` - optional smooth, spatially correlated component in the same scale: a
  stationary Gaussian random field over the ``(theta_h, theta_d)`` bin indices (shared by
  all ``phi_d`` of a bin), with standard deviation ``corr_sigma`` and correlation
  ``exp(-r^2 / (2 L^2))`` at a distance of ``r`` bins (:func:`gaussian_random_field`),
  independent per channel.

``"gaussian-cbrt"`` is what the default likelihood (Gaussian on cube-root values with one
``sigma``) assumes, so a synthetic run's intervals can be checked against the truth
(``"gaussian-log"`` likewise for the ``gaussian_log`` likelihood, :data:`LIKELIHOOD_NOISE`);
the multiplicative kinds are heteroscedastic in cube root, a misspecified noise model
for that likelihood. The same :class:`NoiseModel` simulates the data of the
simulation-based calibration (:mod:`sgdstat.posterior.sbc_brdf`).

Bins where ``cos theta_i`` or ``cos theta_o`` is at or below the horizon
(``<= sgdstat.data.dataset.HORIZON_EPS``) are stored invalid (negative) as in MERL files, and a
``dropout`` fraction of the other samples, drawn at random, too. Everything is drawn from
``numpy.random.default_rng`` seeded per channel from one seed, so the same seed gives the
same bytes.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from sgdstat.config import DEFAULTS
from sgdstat.data.dataset import HORIZON_EPS, Material
from sgdstat.data.merl_io import INVALID_STORED, MERL_DIMS, bin_angles
from sgdstat.data.reference import CHANNELS, published_params
from sgdstat.data.scales import inverse_transform, transform
from sgdstat.geometry import cos_theta_io
from sgdstat.models.cook_torrance import brdf
from sgdstat.models.registry import get_model

__all__ = [
    "NOISE_KINDS",
    "LIKELIHOOD_NOISE",
    "NoiseModel",
    "params_from_sgd",
    "material_params",
    "gaussian_random_field",
    "synthesize",
]

_log = logging.getLogger(__name__)

NOISE_KINDS = ("gaussian-cbrt", "gaussian-log", "lognormal", "student-t", "none")

LIKELIHOOD_NOISE = {"gaussian_cbrt": "gaussian-cbrt", "gaussian_log": "gaussian-log"}
"""The noise kind each Gaussian likelihood kind (:data:`sgdstat.fit.likelihood.KINDS`)
assumes: data simulated with it are the likelihood's own model."""


@dataclass(frozen=True)
class NoiseModel:
    """How synthetic observations scatter around the model (see the module docstring).

    Attributes
    ----------
    kind : {"gaussian-cbrt", "gaussian-log", "lognormal", "student-t", "none"}
        Distribution of the independent residual ``eps`` (of the cube root for
        ``"gaussian-cbrt"``, of ``ln(1 + v cos_i)`` for ``"gaussian-log"``, of the log
        for the others).
    sigma : float
        Standard deviation (``"gaussian-cbrt"``, ``"gaussian-log"``, ``"lognormal"``) or
        scale (``"student-t"``) of ``eps``.
    dof : float or None, default None
        Degrees of freedom of ``"student-t"`` (required there, > 0).
    corr_length : float or None, default None
        Correlation length ``L`` of the correlated component, in bins; None: no component.
    corr_sigma : float
        Standard deviation of the correlated component.
    dropout : float
        Probability that a sample above the horizon is stored invalid, in ``[0, 1)``.

    The defaults of ``kind``, ``sigma``, ``corr_sigma`` and ``dropout`` are the schema's
    ``synthetic`` section (:data:`sgdstat.config.DEFAULTS`: cube-root Gaussian noise,
    ``sigma = 0.01``).
    """

    kind: str = DEFAULTS["synthetic"]["noise"]
    sigma: float = DEFAULTS["synthetic"]["sigma"]
    dof: float | None = None
    corr_length: float | None = None
    corr_sigma: float = DEFAULTS["synthetic"]["corr_sigma"]
    dropout: float = DEFAULTS["synthetic"]["dropout"]

    def __post_init__(self):
        if self.kind not in NOISE_KINDS:
            raise ValueError(f"noise kind must be one of {NOISE_KINDS}, got {self.kind!r}")
        if self.kind != "none" and not self.sigma >= 0:
            raise ValueError(f"sigma must be >= 0, got {self.sigma}")
        if self.kind == "student-t" and not (self.dof is not None and self.dof > 0):
            raise ValueError(f"student-t noise needs dof > 0, got {self.dof}")
        if self.corr_length is not None and not self.corr_length > 0:
            raise ValueError(f"corr_length must be > 0 bins, got {self.corr_length}")
        if not self.corr_sigma >= 0:
            raise ValueError(f"corr_sigma must be >= 0, got {self.corr_sigma}")
        if not 0 <= self.dropout < 1:
            raise ValueError(f"dropout must be in [0, 1), got {self.dropout}")

    def simulate(self, values, rng: np.random.Generator, field=None, *,
                 cos_i=None) -> np.ndarray:
        """Observations of noise-free ``values`` (1/sr, any shape).

        Parameters
        ----------
        values : array_like
        rng : numpy.random.Generator
            Source of ``eps``.
        field : array_like, optional
            The correlated component ``g``, broadcastable to ``values``.
        cos_i : array_like, optional
            ``cos theta_i``, broadcastable to ``values``; needed by ``"gaussian-log"``
            (where it is at or below 0 the observation is not finite).

        Returns
        -------
        ndarray
            Same shape as ``values``.
        """
        f = np.asarray(values, dtype=float)
        if self.kind == "gaussian-log" and cos_i is None:
            raise ValueError("gaussian-log noise needs cos_i")
        if self.kind in ("gaussian-cbrt", "gaussian-log", "lognormal"):
            eps = self.sigma * rng.standard_normal(f.shape)
        elif self.kind == "student-t":
            eps = self.sigma * rng.standard_t(self.dof, size=f.shape)
        else:
            eps = np.zeros(f.shape)
        if field is not None:
            eps = eps + field
        if self.kind == "gaussian-cbrt":
            return (np.cbrt(f) + eps) ** 3
        if self.kind == "gaussian-log":
            with np.errstate(divide="ignore", invalid="ignore"):
                return np.broadcast_to(inverse_transform(
                    "gaussian_log", transform("gaussian_log", f, cos_i) + eps, cos_i), f.shape)
        return f * np.exp(eps)


def params_from_sgd(model: str, sgd_params: Mapping[str, float]) -> dict[str, float]:
    """Parameters of ``model`` that mimic an SGD parameter set.

    ``rho_d, rho_s, F0, F1`` are copied; the lobe comes from the model's ``from_sgd``
    (:class:`~sgdstat.models.spec.ModelSpec`). Beckmann and GGX match the lobe width at
    half maximum of the squared-slope density
    (:func:`sgdstat.models.specs.sgd.half_max_slope2`): Beckmann ``m = sqrt(x_half /
    ln 2)``, exactly the SGD lobe when ``p = 0``; GGX ``alpha = sqrt(x_half / (sqrt 2 -
    1))``. Matching the half width rather than the slope variance keeps the specular
    highlight the same size and works for GGX (whose slope variance is infinite) and for
    the heavy-tailed SGD fits with large ``p``.

    Parameters
    ----------
    model : str
        A registered model (:mod:`sgdstat.models.registry`).
    sgd_params : mapping
        ``rho_d, rho_s, alpha, p, F0, F1``.

    Returns
    -------
    dict
        The parameter names of ``model`` (a copy of the SGD set for ``"sgd"``).
    """
    spec = get_model(model)
    base = {k: float(sgd_params[k]) for k in ("rho_d", "rho_s", "F0", "F1")}
    return {**base, **spec.from_sgd(sgd_params["alpha"], sgd_params["p"])}


def material_params(model: str, material: str) -> list[dict[str, float]]:
    """Per-channel parameters of ``model`` for a material of the published SGD table.

    Parameters
    ----------
    model : str
        A registered model (:mod:`sgdstat.models.registry`).
    material : str
        MERL material name in :func:`sgdstat.data.reference.published_materials`.

    Returns
    -------
    list of dict
        Red, green, blue; derived with :func:`params_from_sgd`.

    Raises
    ------
    KeyError
        If the material is not in the table.
    """
    return [params_from_sgd(model, published_params(material, c)) for c in CHANNELS]


def gaussian_random_field(
    shape: tuple[int, ...], corr_length: float, sigma: float, rng: np.random.Generator
) -> np.ndarray:
    """A stationary Gaussian random field on a grid of any dimension, Gaussian correlation.

    Circulant embedding: white noise is filtered by FFT with the square root of the
    spectrum of the target covariance ``sigma^2 exp(-r^2 / (2 L^2))`` on a grid padded by
    ``ceil(4 L)`` bins per axis (so the periodic wrap-around leaves a correlation below
    ``exp(-8)``), then cropped. The field has exactly that covariance in expectation:
    marginal standard deviation ``sigma``, correlation ``exp(-1/2)`` at ``L`` bins.

    Parameters
    ----------
    shape : tuple of int
        Grid size, e.g. ``(n0, n1)`` or ``(n0, n1, n2)``.
    corr_length : float
        ``L`` in bins (> 0), the same along every axis.
    sigma : float
        Marginal standard deviation.
    rng : numpy.random.Generator

    Returns
    -------
    ndarray, shape ``shape``
    """
    pad = int(np.ceil(4.0 * corr_length))
    padded = tuple(int(n) + pad for n in shape)
    r2 = np.zeros(padded)
    for axis, m in enumerate(padded):
        d = np.minimum(np.arange(m), m - np.arange(m)).astype(float)
        r2 = r2 + (d**2).reshape([-1 if a == axis else 1 for a in range(len(padded))])
    axes = tuple(range(len(padded)))
    spectrum = np.fft.rfftn(np.exp(-r2 / (2.0 * corr_length**2)), axes=axes).real
    white = np.fft.rfftn(rng.standard_normal(padded), axes=axes)
    field = np.fft.irfftn(np.sqrt(np.maximum(spectrum, 0.0)) * white, s=padded, axes=axes)
    return sigma * field[tuple(slice(0, int(n)) for n in shape)]


def _per_channel(params) -> list[Mapping[str, float]]:
    if isinstance(params, Mapping):
        return [params] * 3
    params = list(params)
    if len(params) != 3 or not all(isinstance(p, Mapping) for p in params):
        raise ValueError("params must be one mapping or three (red, green, blue)")
    return params


def synthesize(
    model: str,
    params: Mapping[str, float] | Sequence[Mapping[str, float]] | str,
    *,
    dims: tuple[int, int, int] = MERL_DIMS,
    noise: NoiseModel = NoiseModel(),
    seed: int = 0,
    name: str = "synthetic",
) -> Material:
    """Synthetic measurement of a Cook-Torrance model on a MERL grid.

    Logs a progress line per channel at INFO (:mod:`sgdstat.log`).

    Parameters
    ----------
    model : str
        A registered model (:mod:`sgdstat.models.registry`).
    params : mapping, sequence of three mappings, or str
        One parameter set for all channels, one per channel (red, green, blue), or a
        material name of the published table (:func:`material_params`).
    dims : tuple of int, default (90, 90, 180)
        ``(n_theta_h, n_theta_d, n_phi_d)``.
    noise : NoiseModel, default ``NoiseModel()`` (the schema's: cube-root Gaussian, sigma
        0.01)
    seed : int, default 0
        Seed; channel ``c`` uses the ``c``-th child of ``numpy.random.SeedSequence(seed)``.
    name : str, default "synthetic"
        Material name of the result.

    Returns
    -------
    Material
        ``values`` in 1/sr, shape ``(3, *dims)``, invalid samples ``INVALID_STORED``;
        ``path`` None. Write it with ``sgdstat.data.merl_io.write_merl(path, m.values)``.

    Raises
    ------
    ValueError
        Unknown model, malformed params, or a non-finite model value above the horizon.
    KeyError
        Unknown material name.
    """
    get_model(model)  # an unknown model fails here, before any work
    per_channel = (
        material_params(model, params) if isinstance(params, str) else _per_channel(params)
    )
    th, td, pd = np.meshgrid(*bin_angles(dims), indexing="ij", sparse=True)
    cos_i, cos_o = cos_theta_io(th, td, pd)
    above = (cos_i > HORIZON_EPS) & (cos_o > HORIZON_EPS)
    rngs = [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(3)]
    values = np.empty((3, *dims))
    for c, (p, rng) in enumerate(zip(per_channel, rngs, strict=True)):
        _log.info("%s %s: evaluating %s on a %s grid", name, CHANNELS[c], model,
                  "x".join(map(str, dims)))
        f = np.broadcast_to(brdf(model, p, th, td, pd), dims)
        if not np.isfinite(f[above]).all():
            raise ValueError(f"{model} with {dict(p)} is not finite on the {dims} grid")
        field = None
        if noise.corr_length is not None and noise.corr_sigma > 0:
            field = gaussian_random_field(dims[:2], noise.corr_length, noise.corr_sigma,
                                          rng)[:, :, None]
        observed = noise.simulate(f, rng, field, cos_i=cos_i)
        keep = above & (rng.random(dims) >= noise.dropout)
        values[c] = np.where(keep, observed, INVALID_STORED)
    return Material(name, None, tuple(dims), values)
