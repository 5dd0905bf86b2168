"""One :class:`~sgdstat.models.spec.ModelSpec` per module: ``sgd``, ``beckmann``, ``ggx``.

Each module defines its model's lobe (a :class:`~sgdstat.models.distributions.Distribution`)
and ``SPEC``; :mod:`sgdstat.models.registry` lists them.
"""
