"""The curves the material report plots, computed from its inputs (:mod:`sgdstat.predictive`):
incidence-plane lobe panels, G1 bands, residual maps and Fresnel bands, per channel."""

from __future__ import annotations

import numpy as np

from sgdstat.data.reference import CHANNELS, published_g1, published_params
from sgdstat.posterior.summary import select_draws
from sgdstat.report.inputs import MaterialInputs
from sgdstat.results import FitFile

__all__ = ["theta_o_grid", "lobe_panels", "g1_curves", "residual_maps", "fresnel_bands"]


def theta_o_grid(theta_i_deg: float) -> np.ndarray:
    """Signed viewing angles of a lobe panel, degrees, ascending.

    Every half degree in ``(-89.5, 89.5)``, plus angles geometric in their distance to
    the mirror direction (0.005 to 5 degrees on both sides), which resolve the narrow
    peaks of smooth materials. The mirror direction itself is left out.
    """
    near = np.geomspace(0.005, 5.0, 40)
    grid = np.concatenate([np.arange(-89.25, 89.5, 0.5), theta_i_deg - near,
                           theta_i_deg + near])
    return np.unique(grid[np.abs(grid) < 89.5])


def lobe_panels(inputs: MaterialInputs, *, kind, angles_deg, n_draws, seed, posterior_model):
    from sgdstat.models.cook_torrance import brdf
    from sgdstat.models.distributions import get_distribution
    from sgdstat.predictive import brdf_quantiles, incidence_plane, predictive_quantiles

    material = inputs.material
    published = inputs.metrics.get("published", False)
    names = list(get_distribution(posterior_model).param_names) + ["sigma"]
    if kind == "student_t_cbrt":
        names.append("nu")
    panels = {}
    for c, channel in enumerate(CHANNELS):
        draws = select_draws(inputs.posteriors[channel], names, n_draws, seed + c)
        panels[channel] = {}
        for ti in angles_deg:
            theta_o = theta_o_grid(ti)
            th, td, pd_ = incidence_plane(np.radians(ti), np.radians(theta_o))
            cur = {
                "theta_o_deg": theta_o,
                "data": material.lookup(th, td, pd_)[c],
                "band": predictive_quantiles(posterior_model, kind, draws, th, td, pd_,
                                             seed=seed + c),
                "credible": brdf_quantiles(posterior_model, draws, th, td, pd_,
                                           q=(0.025, 0.975)),
            }
            for model, fit in inputs.fits.items():
                if model != posterior_model:
                    p = FitFile.of(fit).params(channel, get_distribution(model).param_names)
                    cur[model] = brdf(model, p, th, td, pd_)
            if published:
                cur["published"] = brdf("sgd", published_params(material.name, channel),
                                        th, td, pd_)
            panels[channel][ti] = cur
    return panels


def g1_curves(inputs: MaterialInputs):
    from sgdstat.models.g1_approx import g1_approx

    pub = None
    if inputs.metrics.get("published", False):
        table = published_g1()
        pub = table[table["material"] == inputs.material.name].set_index("channel")
    curves = {}
    for channel in CHANNELS:
        band = inputs.g1[channel]["band"]
        theta = np.asarray(band["theta"], float)
        cur = {
            "theta_deg": np.degrees(theta),
            "band": np.array([band["lower"], band["median"], band["upper"]], float),
            "exact": np.asarray(band["exact_ml"], float),
            "exact_band": np.array([band["exact_lower"], band["exact_upper"]], float),
        }
        if pub is not None and channel in pub.index:
            row = pub.loc[channel]
            cur["published"] = g1_approx(theta, row["lambda"], row["c"], row["k"])
        curves[channel] = cur
    return curves


def residual_maps(inputs: MaterialInputs, data_config, posterior_model):
    from sgdstat.data.dataset import channel_kwargs
    from sgdstat.models.cook_torrance import brdf
    from sgdstat.models.distributions import get_distribution
    from sgdstat.predictive import residual_map

    names = get_distribution(posterior_model).param_names
    maps = {}
    for channel in CHANNELS:
        cd = inputs.material.channel(channel, **channel_kwargs(data_config or {}))
        params = FitFile.of(inputs.fits[posterior_model]).params(channel, names)
        f = brdf(posterior_model, params, cd.theta_h, cd.theta_d, cd.phi_d)
        maps[channel] = residual_map(cd.i, cd.j, np.cbrt(cd.value) - np.cbrt(f),
                                     cd.dims[:2])
    return maps


def fresnel_bands(inputs: MaterialInputs, theta_d, n_draws, seed):
    from sgdstat.predictive import fresnel_quantiles

    return {ch: fresnel_quantiles(select_draws(inputs.posteriors[ch], ("F0", "F1"), n_draws,
                                               seed + c), theta_d)
            for c, ch in enumerate(CHANNELS)}

