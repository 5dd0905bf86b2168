"""Microfacet model formulas, each written once for NumPy and CasADi (``xp`` namespaces).

Submodules: :mod:`~sgdstat.models.fresnel`, :mod:`~sgdstat.models.beckmann`,
:mod:`~sgdstat.models.ggx`, :mod:`~sgdstat.models.g1_approx`,
:mod:`~sgdstat.models.distributions`, :mod:`~sgdstat.models.cook_torrance`,
:mod:`~sgdstat.models.sampling`, the SGD modules ``sgd``, ``sgd_table`` and
``sgd_table_cache``, and the model registry: :mod:`~sgdstat.models.spec` (``ModelSpec``),
:mod:`~sgdstat.models.specs` (one spec per model) and :mod:`~sgdstat.models.registry`.
Import what you need from the submodules; this package imports nothing eagerly so that
each submodule stays importable on its own.
"""

__all__: list[str] = []
