"""Microfacet distributions as objects: the lobe-specific part of Cook-Torrance.

A :class:`Distribution` knows its parameter names and evaluates the normal distribution
``D(theta_m)`` and the Smith masking ``G1(theta)`` from a parameter mapping. The
instances are

* :data:`SGD` - Shifted Gamma Distribution (Bagher et al. 2012), params
  ``rho_d, rho_s, alpha, p, F0, F1``; ``D`` from :func:`sgdstat.models.sgd.sgd_D`,
  ``G1`` from the smooth table :func:`sgdstat.models.sgd_table.sgd_G1_smooth`;
* :data:`BECKMANN` - params ``rho_d, rho_s, m, F0, F1``;
* :data:`GGX` - params ``rho_d, rho_s, alpha, F0, F1``;
* :data:`SGD_G1_APPROX` - the SGD lobe with the seed's closed-form G1 approximation
  (:mod:`sgdstat.models.g1_approx`), params ``rho_d, rho_s, alpha, p, lambda, c, k, F0,
  F1``: the model that bbm's ``Bagher`` and the Mitsuba plugin
  :mod:`sgdstat.export.mitsuba_sgd` evaluate (not a fitted model, so not in
  :data:`DISTRIBUTIONS`).

Parameters may be floats, NumPy arrays (broadcast against the angles) or CasADi
symbols; angles in radians. :func:`get_distribution` maps a name to its instance.
"""

from __future__ import annotations

from typing import Any, Mapping

from sgdstat.backend import NUMPY
from sgdstat.models.beckmann import beckmann_D, beckmann_G1
from sgdstat.models.ggx import ggx_D, ggx_G1

__all__ = [
    "Distribution",
    "SGD",
    "BECKMANN",
    "GGX",
    "SGD_G1_APPROX",
    "DISTRIBUTIONS",
    "get_distribution",
]


class Distribution:
    """Base class: a named microfacet lobe with parameters.

    Subclasses set :attr:`name`, :attr:`lobe_names` and :attr:`roughness_name` and
    implement :meth:`_D` and :meth:`_G1`, which receive the lobe parameters in the
    order of :attr:`lobe_names`.

    Attributes
    ----------
    name : str
        Lower-case model name (``"sgd"``, ``"beckmann"``, ``"ggx"``).
    lobe_names : tuple of str
        Parameters of the lobe shape.
    roughness_name : str
        The lobe parameter used as GGX ``alpha`` by the importance-sampling proposal.
    param_names : tuple of str
        ``("rho_d", "rho_s") + lobe_names + ("F0", "F1")``.
    """

    name: str = ""
    lobe_names: tuple[str, ...] = ()
    roughness_name: str = ""

    @property
    def param_names(self) -> tuple[str, ...]:
        return ("rho_d", "rho_s", *self.lobe_names, "F0", "F1")

    def lobe(self, params: Mapping[str, Any]) -> tuple:
        """The lobe parameters of ``params`` in :attr:`lobe_names` order.

        Raises
        ------
        KeyError
            If a lobe parameter is missing.
        """
        missing = [k for k in self.lobe_names if k not in params]
        if missing:
            raise KeyError(
                f"{self.name} needs parameters {list(self.lobe_names)}; missing {missing}"
            )
        return tuple(params[k] for k in self.lobe_names)

    def D(self, theta_m, params: Mapping[str, Any], *, xp=NUMPY):
        """Normal distribution ``D(theta_m)`` in 1/sr, zero for ``theta_m > pi/2``.

        Parameters
        ----------
        theta_m : array_like or symbol
            Polar angle of the microfacet normal, radians.
        params : mapping
            Must hold the lobe parameters (extra keys are ignored).
        xp : Namespace, optional

        Returns
        -------
        array_like
            Broadcast shape of ``theta_m`` and the lobe parameters.
        """
        return self._D(theta_m, *self.lobe(params), xp=xp)

    def G1(self, theta, params: Mapping[str, Any], *, xp=NUMPY):
        """Smith masking ``G1(theta)`` in [0, 1], zero below the horizon.

        Parameters
        ----------
        theta : array_like or symbol
            Polar angle of the direction, radians.
        params : mapping
            Must hold the lobe parameters.
        xp : Namespace, optional

        Returns
        -------
        array_like
            Broadcast shape of ``theta`` and the lobe parameters.
        """
        return self._G1(theta, *self.lobe(params), xp=xp)

    def _D(self, theta_m, *lobe, xp):
        raise NotImplementedError

    def _G1(self, theta, *lobe, xp):
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"<Distribution {self.name}: {', '.join(self.param_names)}>"


class BeckmannDistribution(Distribution):
    """Beckmann lobe with RMS slope ``m`` (:mod:`sgdstat.models.beckmann`)."""

    name = "beckmann"
    lobe_names = ("m",)
    roughness_name = "m"

    def _D(self, theta_m, m, *, xp):
        return beckmann_D(theta_m, m, xp=xp)

    def _G1(self, theta, m, *, xp):
        return beckmann_G1(theta, m, xp=xp)


class GGXDistribution(Distribution):
    """GGX lobe with roughness ``alpha`` (:mod:`sgdstat.models.ggx`)."""

    name = "ggx"
    lobe_names = ("alpha",)
    roughness_name = "alpha"

    def _D(self, theta_m, alpha, *, xp):
        return ggx_D(theta_m, alpha, xp=xp)

    def _G1(self, theta, alpha, *, xp):
        return ggx_G1(theta, alpha, xp=xp)


class SGDDistribution(Distribution):
    """Shifted Gamma lobe with ``alpha, p`` (Bagher et al. 2012).

    Delegates to :func:`sgdstat.models.sgd.sgd_D` and
    :func:`sgdstat.models.sgd_table.sgd_G1_smooth`, imported on first use.
    """

    name = "sgd"
    lobe_names = ("alpha", "p")
    roughness_name = "alpha"

    def _D(self, theta_m, alpha, p, *, xp):
        from sgdstat.models.sgd import sgd_D

        return sgd_D(theta_m, alpha, p, xp=xp)

    def _G1(self, theta, alpha, p, *, xp):
        from sgdstat.models.sgd_table import sgd_G1_smooth

        return sgd_G1_smooth(theta, alpha, p, xp=xp)


class SGDApproxG1Distribution(Distribution):
    """Shifted Gamma lobe ``alpha, p`` whose G1 is the approximation ``lambda, c, k``."""

    name = "sgd_g1_approx"
    lobe_names = ("alpha", "p", "lambda", "c", "k")
    roughness_name = "alpha"

    def _D(self, theta_m, alpha, p, lam, c, k, *, xp):
        from sgdstat.models.sgd import sgd_D

        return sgd_D(theta_m, alpha, p, xp=xp)

    def _G1(self, theta, alpha, p, lam, c, k, *, xp):
        from sgdstat.models.g1_approx import g1_approx

        return g1_approx(theta, lam, c, k, xp=xp)


SGD = SGDDistribution()
BECKMANN = BeckmannDistribution()
GGX = GGXDistribution()
SGD_G1_APPROX = SGDApproxG1Distribution()
DISTRIBUTIONS = {d.name: d for d in (SGD, BECKMANN, GGX)}


def get_distribution(name) -> Distribution:
    """The :class:`Distribution` called ``name`` (case-insensitive).

    Parameters
    ----------
    name : str or Distribution
        ``"sgd"``, ``"beckmann"`` or ``"ggx"``; a :class:`Distribution` is returned as is.

    Raises
    ------
    ValueError
        If ``name`` is not a known distribution.
    """
    if isinstance(name, Distribution):
        return name
    key = str(name).lower()
    if key not in DISTRIBUTIONS:
        raise ValueError(
            f"unknown distribution {name!r}; valid names: {', '.join(sorted(DISTRIBUTIONS))}"
        )
    return DISTRIBUTIONS[key]
