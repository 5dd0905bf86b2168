"""Likelihoods of measured BRDF samples given a Cook-Torrance model (one formula, two backends).

For the samples ``i = 1..n`` of one channel (inside the grazing cut) with measured value
``y_i`` (1/sr), model value ``f_i(theta)`` (1/sr) and weight ``w_i >= 0``, the weighted
log-likelihood is::

    loglike(theta, noise) = sum_i w_i log p(r_i | noise)

with the residual ``r_i = T(y_i) - T(f_i(theta))`` of a variance-stabilising transform
``T``. The kinds (see ``docs/likelihood.md`` for the reasoning):

``"gaussian_cbrt"`` (default)
    ``T(v) = cbrt(v)``; ``r_i ~ N(0, sigma^2)``.
``"student_t_cbrt"``
    ``T(v) = cbrt(v)``; ``r_i / sigma ~ t_nu`` (heavy tails for outliers near grazing).
``"gaussian_log"``
    ``T(v) = ln(1 + v cos theta_i)`` (Löw et al. 2012); ``r_i ~ N(0, sigma^2)``.

Weights are ``w_i = count_i * weight_i`` from the data layer (:func:`sample_weights`):
``w_i = 1`` over the valid samples inside the grazing cut for a full grid with uniform
weights; for a stratified subsample each kept sample's ``count`` is the number of raw
samples it represents, so ``sum_i w_i`` (``total_weight``)
is the number of raw samples and ``loglike`` estimates the full-data log-likelihood. The
data transform's Jacobian is not included (it does not depend on the parameters), so
log-likelihoods of different kinds are not comparable.

The *fit objective* (:meth:`Likelihood.objective`) is normalised per unit weight:

* Gaussian kinds: ``S(theta) = sum_i w_i r_i^2 / (2 W)``, ``W = sum_i w_i``, which does
  not involve ``sigma``; the maximum-likelihood ``sigma`` is then ``sqrt(2 S)``
  (:meth:`Likelihood.profile_noise`), and ``-loglike / W = log(sigma) + 1/2 log(2 pi)
  + S / sigma^2``.
* Student-t: ``-loglike(theta, sigma, nu) / W`` (noise parameters optimised jointly).

Everything is xp-generic: with ``xp=CASADI`` and CasADi scalar parameters the data
columns stay numeric constants and the result is one vectorised expression (the
per-iteration cost of a fit is linear in ``n``); with ``xp=NUMPY`` and parameters of
shape (nw, 1) the result is batched over walkers.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from sgdstat.backend import NUMPY
from sgdstat.config import DEFAULTS
from sgdstat.data.dataset import DatasetError
from sgdstat.data.scales import transform
from sgdstat.fit.transforms import NOISE_PARAMS, ParameterSpace, parameter_space
from sgdstat.geometry import cos_theta_io

__all__ = [
    "KINDS",
    "FitDataError",
    "Likelihood",
    "lgamma",
    "loglike_from_objective",
    "sample_objective",
    "sample_weights",
]

KINDS = tuple(NOISE_PARAMS)
"""The likelihood kinds: ``("gaussian_cbrt", "student_t_cbrt", "gaussian_log")``."""

_LOG_2PI = math.log(2.0 * math.pi)


class FitDataError(DatasetError):
    """A channel cannot be fitted (no sample in the cut, all zero, non-finite values).

    The message names the material and the channel. A subclass of
    :class:`sgdstat.data.dataset.DatasetError`, so the console script reports it as one line.
    """


def lgamma(x, xp=NUMPY):
    """``ln Gamma(x)`` for ``x > 0`` with the namespace's operations only.

    Shifts the argument by 8 (``ln Gamma(x) = ln Gamma(x + 8) - ln prod_{k<8}(x + k)``) and
    uses Stirling's series to the ``z^-7`` term; absolute error below ``1e-11`` for
    ``x > 0`` (CasADi has no ``lgamma``). Used for the Student-t normalisation.

    Parameters
    ----------
    x : float, array_like or CasADi symbol, ``x > 0``
    xp : Namespace

    Returns
    -------
    Same shape as ``x``.
    """
    prod = x
    for k in range(1, 8):
        prod = prod * (x + k)
    z = x + 8.0
    iz = 1.0 / z
    iz2 = iz * iz
    series = iz * (1.0 / 12 - iz2 * (1.0 / 360 - iz2 * (1.0 / 1260 - iz2 / 1680)))
    return (z - 0.5) * xp.log(z) - z + 0.5 * _LOG_2PI + series - xp.log(prod)


def sample_objective(kind: str, r, noise: dict, xp=NUMPY):
    """One sample's contribution to the fit objective per unit weight.

    :meth:`Likelihood.objective` is ``sum_i w_i s(r_i) / W`` with ``s`` this function:
    ``r^2 / 2`` for the Gaussian kinds (``noise`` unused) and the negative Student-t log
    density ``(nu + 1)/2 ln(1 + r^2 / (nu sigma^2)) - ln c(nu, sigma)`` for
    ``"student_t_cbrt"`` (``noise`` has ``sigma`` and ``nu``, broadcasting against ``r``).
    """
    if kind != "student_t_cbrt":
        return 0.5 * r * r
    nu, sigma = noise["nu"], noise["sigma"]
    log_c = (lgamma((nu + 1.0) / 2.0, xp) - lgamma(nu / 2.0, xp)
             - 0.5 * xp.log(nu * math.pi) - xp.log(sigma))
    return (nu + 1.0) / 2.0 * xp.log1p(r * r / (nu * sigma * sigma)) - log_c


def loglike_from_objective(kind: str, objective, sigma, total, xp=NUMPY):
    """The weighted log-likelihood from the fit objective ``S`` (per unit weight).

    ``-W S / sigma^2 - W (ln sigma + ln(2 pi) / 2)`` for the Gaussian kinds (``S`` is
    ``sum_i w_i r_i^2 / (2 W)``) and ``-W S`` for ``"student_t_cbrt"`` (``sigma`` unused);
    ``W`` is ``total``, the total weight. ``objective`` and ``sigma`` broadcast.
    """
    if kind == "student_t_cbrt":
        return -total * objective
    return -total * objective / (sigma * sigma) - total * (xp.log(sigma) + 0.5 * _LOG_2PI)


def _label(channel_data) -> str:
    material = getattr(channel_data, "material", None) or "<unnamed material>"
    channel = getattr(channel_data, "channel_name", None)
    if channel is None:
        channel = getattr(channel_data, "channel", None)
    channel = "<unnamed channel>" if channel is None else channel
    return f"material {material!r}, channel {channel!r}"


def sample_weights(channel_data) -> np.ndarray:
    """The per-sample weights ``w_i = count_i * weight_i`` the likelihood uses, shape (n,).

    Follows :mod:`sgdstat.data.dataset`: ``count`` is the number of raw samples a sample stands
    for and ``weight`` the weight of each of them, so ``sum_i w_i term_i`` estimates the sum
    over the raw data. A missing column counts as ones.
    """
    n = np.asarray(channel_data.value).size
    w = np.ones(n)
    for attr in ("count", "weight"):
        col = getattr(channel_data, attr, None)
        if col is not None:
            w = w * np.asarray(col, dtype=float).reshape(-1)
    return w


class Likelihood:
    """Weighted likelihood of one channel's samples under a Cook-Torrance model.

    Parameters
    ----------
    channel_data : object
        One channel's samples (``sgdstat.data.dataset.ChannelData``): 1-D arrays ``theta_h``,
        ``theta_d``, ``phi_d`` (radians), ``value`` (1/sr), optional ``cos_i`` (computed
        from the angles when absent) and ``weight``, ``count`` (see
        :func:`sample_weights`); optional ``material`` and ``channel`` labels for messages.
    model : str
        A registered model (:mod:`sgdstat.models.registry`).
    kind : {"gaussian_cbrt", "student_t_cbrt", "gaussian_log"}
    space : ParameterSpace, optional
        Default ``parameter_space(model, kind)``.

    Raises
    ------
    FitDataError
        No sample with positive weight, a non-finite value/angle/weight, a negative weight
        or an all-zero channel; the message names the material and channel.
    """

    def __init__(self, channel_data, model, kind=DEFAULTS["fit"]["likelihood"], *,
                 space: ParameterSpace | None = None):
        if kind not in KINDS:
            raise ValueError(f"unknown likelihood kind {kind!r}; expected one of {KINDS}")
        self.model = model.lower()
        self.kind = kind
        self.space = space if space is not None else parameter_space(self.model, kind)
        if self.space.model != self.model or self.space.kind != kind:
            raise ValueError("space was built for another model or likelihood kind")
        self.label = _label(channel_data)
        cols = {k: np.asarray(getattr(channel_data, k), dtype=float).reshape(-1)
                for k in ("theta_h", "theta_d", "phi_d", "value")}
        w = sample_weights(channel_data)
        cos_i = getattr(channel_data, "cos_i", None)
        if cos_i is None:
            cos_i = cos_theta_io(cols["theta_h"], cols["theta_d"], cols["phi_d"])[0]
        cols["cos_i"] = np.asarray(cos_i, dtype=float).reshape(-1)
        n = cols["value"].size
        if n == 0 or w.size != n or not np.all(np.isfinite(w)) or np.any(w < 0) \
                or not w.sum() > 0:
            if n == 0 or (w.size == n and np.all(np.isfinite(w)) and np.all(w >= 0)):
                raise FitDataError(f"{self.label}: no valid sample inside the grazing cut")
            raise FitDataError(f"{self.label}: weights must be {n} finite non-negative values")
        for k, v in cols.items():
            if v.size != n:
                raise FitDataError(f"{self.label}: column {k} has {v.size} entries, expected {n}")
            bad = ~np.isfinite(v)
            if bad.any():
                raise FitDataError(
                    f"{self.label}: {int(bad.sum())} non-finite {k} value(s), first at sample "
                    f"{int(np.flatnonzero(bad)[0])}")
        keep = w > 0
        if not keep.all():
            cols = {k: v[keep] for k, v in cols.items()}
            w = w[keep]
        if not np.any(cols["value"] != 0):
            raise FitDataError(f"{self.label}: every sample is zero (an all-zero channel)")
        self.theta_h, self.theta_d, self.phi_d = cols["theta_h"], cols["theta_d"], cols["phi_d"]
        self.value, self.cos_i = cols["value"], cols["cos_i"]
        self.weight = w
        self.total_weight = float(w.sum())
        self.n = int(w.size)
        self._geometry = None
        self._last_point = None
        self.target = self._transform(self.value, NUMPY)

    # ---------------------------------------------------------------- pieces
    def _transform(self, v, xp):
        cos_i = self.cos_i if xp is NUMPY else ca.DM(self.cos_i)
        return transform(self.kind, v, cos_i, xp)

    def model_values(self, natural: dict, *, xp=NUMPY):
        """Model BRDF at the samples (1/sr): (n,) for floats, (nw, n) for (nw, 1) arrays,
        (n, 1) expression for CasADi scalars.

        The NumPy values of the last float parameter point are kept (read-only), so that
        :meth:`gaussian_sigma`, :meth:`objective` and :meth:`loglike` at one point (as
        :func:`sgdstat.fit.objective_at` and the metrics call them) evaluate the model
        once.
        """
        from sgdstat.models.cook_torrance import Geometry, brdf_at

        params = {k: natural[k] for k in self.space.model_names}
        if xp is not NUMPY:
            return brdf_at(self.model, params,
                           Geometry(self.theta_h, self.theta_d, self.phi_d, xp), xp=xp)
        params = {k: _as_column(v) for k, v in params.items()}
        key = tuple(params.values())
        point = all(isinstance(v, float) for v in key)
        if point and self._last_point is not None and self._last_point[0] == key:
            return self._last_point[1]
        values = brdf_at(self.model, params, self.geometry(), xp=NUMPY)
        if point:
            values = np.array(values, dtype=float)
            values.flags.writeable = False
            self._last_point = (key, values)
        return values

    def geometry(self):
        """The samples' NumPy :class:`~sgdstat.models.cook_torrance.Geometry` (cached)."""
        from sgdstat.models.cook_torrance import Geometry

        if self._geometry is None:
            self._geometry = Geometry(self.theta_h, self.theta_d, self.phi_d, NUMPY)
        return self._geometry

    def _data(self, xp, data):
        """``(target, weight, W)``: NumPy arrays, CasADi constants, or the given symbols."""
        if data is not None:
            return data
        if xp is NUMPY:
            return self.target, self.weight, self.total_weight
        return ca.DM(self.target), ca.DM(self.weight), self.total_weight

    def symbolic_data(self):
        """CasADi symbols for the data-dependent columns and their numeric values.

        Returns
        -------
        data : tuple
            ``(target, weight, W)``: MX symbols of shapes (n, 1), (n, 1), (1, 1), to pass
            as ``data=`` to :meth:`loglike` / :meth:`objective`. The geometry (angles)
            stays numeric, so one expression serves every channel with the same samples.
        symbol : casadi.MX
            Their concatenation, shape (2n + 1, 1) (e.g. an NLP parameter).
        values : ndarray, shape (2n + 1,)
            The matching numbers for this likelihood: ``T(y)``, ``w``, ``W``.
        """
        target = ca.MX.sym("target", self.n)
        weight = ca.MX.sym("weight", self.n)
        total = ca.MX.sym("W")
        values = np.concatenate([self.target, self.weight, [self.total_weight]])
        return (target, weight, total), ca.vertcat(target, weight, total), values

    def _residuals(self, natural, xp, data=None):
        target = self._data(xp, data)[0]
        return target - self._transform(self.model_values(natural, xp=xp), xp)

    def residuals(self, natural: dict) -> np.ndarray:
        """``T(y_i) - T(f_i)`` per sample (NumPy), shape (n,) (or (nw, n) for batched input)."""
        return self._residuals(natural, NUMPY)

    def _wsum(self, per_sample, xp, data=None):
        """``sum_i w_i a_i``: (nw, n) -> (nw,), (n,) -> scalar, CasADi (n,1) -> scalar."""
        weight = self._data(xp, data)[1]
        if xp is NUMPY:
            return per_sample @ weight
        return ca.dot(weight, per_sample)

    def weighted_sse(self, natural: dict, *, xp=NUMPY, data=None):
        """``sum_i w_i r_i^2`` (the model part of every kind's log-likelihood)."""
        r = self._residuals(natural, xp, data)
        return self._wsum(r * r, xp, data)

    # ----------------------------------------------------------- likelihoods
    def loglike(self, natural: dict, *, xp=NUMPY, data=None):
        """Weighted log-likelihood ``sum_i w_i log p(r_i | noise)``.

        Parameters
        ----------
        natural : dict
            Model and noise parameters (``space.names``): floats, NumPy arrays of shape
            (nw, 1) or (nw,) (one row per walker), or CasADi scalar expressions.
        xp : Namespace
        data : tuple, optional
            CasADi only: symbolic data columns from :meth:`symbolic_data`.

        Returns
        -------
        float, array of shape (nw,), or CasADi scalar
        """
        total = self._data(xp, data)[2]
        flat = _as_flat if xp is NUMPY else _identity
        return loglike_from_objective(self.kind, self.objective(natural, xp=xp, data=data),
                                      flat(natural["sigma"]), total, xp)

    def pointwise_loglike(self, natural: dict) -> np.ndarray:
        """Log density ``log p(r_i | noise)`` of each sample (NumPy), unweighted.

        :meth:`loglike` is ``sum_i w_i`` of it. ``natural`` as for :meth:`loglike`
        (floats, or arrays of shape (nw,) or (nw, 1)); returns shape (n,) or (nw, n).
        """
        noise = {k: _as_column(natural[k]) for k in NOISE_PARAMS[self.kind]}
        s = sample_objective(self.kind, self._residuals(natural, NUMPY), noise)
        return loglike_from_objective(self.kind, s, noise["sigma"], 1.0)

    def objective(self, natural: dict, *, xp=NUMPY, data=None):
        """Fit objective per unit weight (see the module docstring).

        Gaussian kinds: ``sum_i w_i r_i^2 / (2 W)`` (noise parameters ignored).
        Student-t: ``-loglike / W``. ``data`` as for :meth:`loglike`.
        """
        total = self._data(xp, data)[2]
        if self.kind != "student_t_cbrt":
            return self.weighted_sse(natural, xp=xp, data=data) / (2.0 * total)
        column = _as_column if xp is NUMPY else _identity
        noise = {n: column(natural[n]) for n in ("sigma", "nu")}
        r = self._residuals(natural, xp, data)
        return self._wsum(sample_objective(self.kind, r, noise, xp), xp, data) / total

    def gaussian_sigma(self, natural: dict) -> float:
        """Closed-form maximum-likelihood ``sigma = sqrt(sum w r^2 / W)`` (Gaussian kinds)."""
        return float(np.sqrt(self.weighted_sse(natural) / self.total_weight))


def _as_column(v):
    """Floats stay floats; arrays of shape (nw,) or (nw, 1) become (nw, 1)."""
    a = np.asarray(v, dtype=float)
    if a.ndim == 0:
        return float(a)
    return a.reshape(-1, 1)


def _as_flat(v):
    """Floats stay floats; arrays of shape (nw,) or (nw, 1) become (nw,)."""
    a = np.asarray(v, dtype=float)
    return float(a) if a.ndim == 0 else a.reshape(-1)


def _identity(v):
    return v
