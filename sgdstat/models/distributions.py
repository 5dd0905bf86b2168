"""Microfacet distributions as objects: the lobe-specific part of Cook-Torrance.

A :class:`Distribution` knows its parameter names and evaluates the normal distribution
``D(theta_m)`` and the Smith masking ``G1(theta)`` from a parameter mapping. The lobes of
the fitted models are defined with their specs (:mod:`sgdstat.models.specs`) and found by
name with :func:`get_distribution`. This module adds :data:`SGD_G1_APPROX`: the SGD lobe
with the seed's closed-form G1 approximation (:mod:`sgdstat.models.g1_approx`), params
``rho_d, rho_s, alpha, p, lambda, c, k, F0, F1``, the model that bbm's ``Bagher`` and the
Mitsuba plugin :mod:`sgdstat.export.mitsuba_sgd` evaluate (not a fitted model, so not
registered).

Parameters may be floats, NumPy arrays (broadcast against the angles) or CasADi
symbols; angles in radians.
"""

from __future__ import annotations

from typing import Any, Mapping

from sgdstat.backend import NUMPY

__all__ = ["Distribution", "SGD_G1_APPROX", "get_distribution"]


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


SGD_G1_APPROX = SGDApproxG1Distribution()


def get_distribution(name) -> Distribution:
    """The :class:`Distribution` of the registered model ``name`` (case-insensitive).

    Parameters
    ----------
    name : str or Distribution
        A name of :mod:`sgdstat.models.registry`; a :class:`Distribution` is returned as
        is.

    Raises
    ------
    ValueError
        If ``name`` is not a registered model.
    """
    if isinstance(name, Distribution):
        return name
    from sgdstat.models.registry import get_model

    return get_model(name).distribution
