"""The model registry: every consumer takes its models from it.

Adding a model is one module of ``sgdstat/models/specs/`` (its lobe and ``SPEC``), its
entry in ``sgdstat.models.registry.MODELS`` and its name in the schema's ``model`` enum
(checked in ``test_config_schema.py``). The test below registers a model that exists
nowhere else, ``dummy`` (a GGX lobe under another parameter name, with a derived
quantity), and checks that each consumer sees it: the fit's parameter space, start design
and compiled objective, the priors, the synthetic generator, the command line, the
posterior's derived quantities, the tables, the report and the figures.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from sgdstat.models import registry
from sgdstat.models.distributions import Distribution, get_distribution
from sgdstat.models.ggx import ggx_D, ggx_G1
from sgdstat.models.spec import SHARED_BOUNDS, ModelSpec


class _DummyDistribution(Distribution):
    name = "dummy"
    lobe_names = ("q",)
    roughness_name = "q"

    def _D(self, theta_m, q, *, xp):
        return ggx_D(theta_m, q, xp=xp)

    def _G1(self, theta, q, *, xp):
        return ggx_G1(theta, q, xp=xp)


DUMMY = ModelSpec(
    distribution=_DummyDistribution(),
    bounds={"q": (1e-3, 1.5)},
    log_scale=frozenset({"q"}),
    priors={"q": {"dist": "loguniform", "low": 1e-3, "high": 1.5}},
    start_grid={"q": (0.05, 0.2, 0.6)},
    from_sgd=lambda alpha, p: {"q": 0.1 + alpha},
    style={"color": "#123456", "ls": ":", "lw": 0.7},
    derived={"q2": lambda params: params["q"] ** 2},
)
TRUTH = {"rho_d": 0.2, "rho_s": 0.5, "q": 0.15, "F0": 0.05, "F1": 0.0}


@pytest.fixture
def dummy(monkeypatch):
    monkeypatch.setitem(registry.MODELS, "dummy", DUMMY)
    return DUMMY


def test_registry_lookup():
    assert registry.names() == ("sgd", "beckmann", "ggx")
    assert registry.get_model("GGX") is registry.MODELS["ggx"]
    spec = registry.MODELS["sgd"]
    assert registry.get_model(spec) is spec
    assert spec.param_names == ("rho_d", "rho_s", "alpha", "p", "F0", "F1")
    with pytest.raises(ValueError, match="unknown model 'phong'; valid names: beckmann, ggx"):
        registry.get_model("phong")


def test_a_spec_must_describe_every_lobe_parameter():
    with pytest.raises(ValueError, match="bounds must name the lobe parameters"):
        replace(DUMMY, bounds={})
    with pytest.raises(ValueError, match="priors must name"):
        replace(DUMMY, priors={"q": {}, "r": {}})
    with pytest.raises(ValueError, match="start_grid names"):
        replace(DUMMY, start_grid={"r": (1.0,)})


def test_one_prior_per_parameter_name(monkeypatch):
    other = replace(DUMMY, priors={"q": {"dist": "uniform", "low": 0.0, "high": 1.0}})
    monkeypatch.setitem(registry.MODELS, "dummy", DUMMY)
    monkeypatch.setitem(registry.MODELS, "other", other)
    with pytest.raises(ValueError, match="different priors"):
        registry.model_priors()


def test_the_fit_takes_names_bounds_log_scale_and_starts_from_the_spec(dummy):
    from sgdstat.data.synth import NoiseModel, synthesize
    from sgdstat.fit.likelihood import Likelihood
    from sgdstat.fit.mle import fit_channel
    from sgdstat.fit.starts import start_points
    from sgdstat.fit.transforms import NOISE_BOUNDS, parameter_space

    space = parameter_space("dummy")
    assert space.names == ("rho_d", "rho_s", "q", "F0", "F1", "sigma")
    assert space.bounds["q"] == (1e-3, 1.5) and space.bounds["rho_s"] == SHARED_BOUNDS["rho_s"]
    assert space.bounds["sigma"] == NOISE_BOUNDS["sigma"]
    assert space.log_scale == {"q", "sigma"}
    lo, hi = space.box_bounds()
    assert (lo[2], hi[2]) == (math.log(1e-3), math.log(1.5))
    assert parameter_space("dummy", bounds={"alpha": (0.1, 1.0)}).names == space.names

    data = synthesize("dummy", TRUTH, dims=(10, 10, 20), noise=NoiseModel(kind="none"),
                      seed=1).channel(0)
    starts = start_points(Likelihood(data, "dummy"))
    assert [s["q"] for s in starts] == list(DUMMY.start_grid["q"])
    fit = fit_channel(data, "dummy", subsample=None, laplace=False)
    assert fit.success and fit.names == list(space.names)
    assert fit.params["q"] == pytest.approx(TRUTH["q"], rel=1e-6)


def test_priors_synthetic_data_and_derived_quantities_follow_the_spec(dummy):
    from sgdstat.data.synth import params_from_sgd
    from sgdstat.posterior.priors import LogUniform, Prior, default_priors
    from sgdstat.posterior.summary import add_derived

    assert default_priors()["q"] == DUMMY.priors["q"]
    prior = Prior(("rho_d", "rho_s", "q", "F0", "F1", "sigma"))
    assert prior.marginals["q"] == LogUniform(1e-3, 1.5)
    sgd = {"rho_d": 0.1, "rho_s": 0.2, "alpha": 0.3, "p": 0.5, "F0": 0.4, "F1": 0.0}
    assert params_from_sgd("dummy", sgd) == {"rho_d": 0.1, "rho_s": 0.2, "F0": 0.4, "F1": 0.0,
                                              "q": pytest.approx(0.4)}
    out = add_derived({"q": np.array([[0.5, 2.0]])}, "dummy")
    np.testing.assert_array_equal(out["q2"], [[0.25, 4.0]])
    assert get_distribution("dummy") is DUMMY.distribution


def test_the_command_line_offers_the_model(dummy):
    from sgdstat.cli import build_parser

    args = build_parser().parse_args(["fit", "x.binary", "--model", "dummy", "--out", "o.json"])
    assert args.model == "dummy"
    assert build_parser().parse_args(["synth", "--material", "m", "--out", "o.binary",
                                      "--model", "dummy"]).model == "dummy"


def test_tables_report_and_figures_follow_the_spec(dummy, monkeypatch):
    import pandas as pd

    from sgdstat.export.mitsuba import mitsuba_models
    from sgdstat.report.figures import line_styles
    from sgdstat.report.material_tables import parameter_table
    from sgdstat.tables import TableInputs, build_tables, params_table

    entry = {"params": {**TRUTH, "sigma": 0.01}, "std_errors": {}, "status": "Solve_Succeeded",
             "success": True, "hessian_pd": True}
    inputs = TableInputs(
        fits={("dummy", "m"): {"channels": {"red": entry}}},
        metrics={"m": {"channels": {"red": {"models": {"dummy": {"cbrt_rms": 0.1}}}}}},
    )
    t = params_table("dummy", inputs, ["m"], posterior_model="sgd")
    assert list(t.columns[:9]) == ["material", "channel", *DUMMY.param_names, "q2", "error"]
    assert t.loc[0, "q2"] == pytest.approx(TRUTH["q"] ** 2)
    with pytest.raises(ValueError, match="G1 approximation"):
        build_tables(inputs, ["m"], ["dummy"], posterior_model="dummy")

    summary = pd.DataFrame({"median": [0.15, 0.0225], "sd": 0.01, "eti95_low": [0.1, 0.01],
                            "eti95_high": [0.2, 0.04]},
                           index=pd.Index(["q", "q2"], name="parameter"))
    diag = {"diagnostics": {"rhat": {}, "ess_bulk": {}, "ess_tail": {}, "tau": {}}}
    rows = parameter_table(entry, summary, diag).set_index("parameter")
    assert rows.loc["q2", "ML"] == pytest.approx(TRUTH["q"] ** 2)

    assert list(line_styles())[:4] == ["sgd", "beckmann", "ggx", "dummy"]
    assert line_styles()["dummy"] == DUMMY.style
    assert "dummy" not in mitsuba_models()
    monkeypatch.setitem(registry.MODELS, "dummy", replace(DUMMY, mitsuba=True))
    assert mitsuba_models()["dummy"] == "q"


def test_the_sgd_table_spans_the_sgd_box():
    from sgdstat.models.sgd_table import DEFAULT_SPEC

    sgd = registry.MODELS["sgd"]
    assert np.exp([DEFAULT_SPEC.log_alpha.breaks[0], DEFAULT_SPEC.log_alpha.breaks[-1]]) \
        == pytest.approx(sgd.bounds["alpha"], rel=1e-15)
    assert (DEFAULT_SPEC.p.breaks[0], DEFAULT_SPEC.p.breaks[-1]) == sgd.bounds["p"]
    assert sgd.g1_table and sgd.g1_approximation and not sgd.mitsuba


def test_published_columns_are_the_sgd_parameters():
    from sgdstat.data.reference import SGD_PARAMS, published_sgd

    assert SGD_PARAMS == registry.MODELS["sgd"].param_names
    assert set(SGD_PARAMS) <= set(published_sgd().columns)
