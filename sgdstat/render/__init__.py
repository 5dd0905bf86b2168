"""Sphere renders of measured and fitted BRDFs, and their CIEDE2000 comparison.

Submodules (see ``docs/render.md``):

* :mod:`~sgdstat.render.lighting` - procedural sky with a sun disc, distant point light;
* :mod:`~sgdstat.render.sphere` - orthographic sphere, Monte Carlo (sky) and
  deterministic (point light) estimators;
* :mod:`~sgdstat.render.material` - a BRDF with its importance-sampling proposal;
* :mod:`~sgdstat.render.proposal` - the seed importance-sampling proposal;
* :mod:`~sgdstat.render.analytic` - fitted Cook-Torrance models as render materials;
* :mod:`~sgdstat.render.merl_lookup` - trilinear lookup of MERL-format tables;
* :mod:`~sgdstat.render.color` - exposure, tone mapping, sRGB, CIELAB, CIEDE2000;
* :mod:`~sgdstat.render.compare` - Delta E maps and statistics, the per-material
  comparison and its files.
"""

from sgdstat.render.analytic import AnalyticBRDF, analytic_material
from sgdstat.render.color import (
    delta_e_ciede2000,
    reinhard_exposure,
    rgb_to_lab,
    to_display,
    tonemap,
)
from sgdstat.render.compare import (
    Comparison,
    compare_renders,
    delta_e_map,
    delta_e_stats,
    load_fit,
    load_posterior_mean,
    render_comparison,
    save_heatmap,
    save_image,
    write_comparison,
)
from sgdstat.render.lighting import PointLight, SkyEnvironment, make_lighting
from sgdstat.render.material import Material
from sgdstat.render.merl_lookup import MerlTable
from sgdstat.render.proposal import SeedProposal
from sgdstat.render.sphere import SphereView, render_sphere, render_spheres

__all__ = [
    "AnalyticBRDF",
    "Comparison",
    "Material",
    "MerlTable",
    "PointLight",
    "SeedProposal",
    "SkyEnvironment",
    "SphereView",
    "analytic_material",
    "compare_renders",
    "delta_e_ciede2000",
    "delta_e_map",
    "delta_e_stats",
    "load_fit",
    "load_posterior_mean",
    "make_lighting",
    "reinhard_exposure",
    "render_comparison",
    "render_sphere",
    "render_spheres",
    "rgb_to_lab",
    "save_heatmap",
    "save_image",
    "to_display",
    "tonemap",
    "write_comparison",
]
