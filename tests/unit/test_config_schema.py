"""The configuration schema against the library: its enums are the library's names, its
defaults are the ones the library and the command line use, ``config/config.yaml`` lists
them, and library modules do not import the workflow glue."""

from __future__ import annotations

import inspect
import os
from pathlib import Path

import pytest
import yaml

from sgdstat.config import DEFAULTS, SCHEMA

ROOT = Path(__file__).resolve().parents[2]
PROPS = SCHEMA["properties"]


def _enum(node):
    """The enum of a schema node, following a local ``$ref``."""
    if "$ref" in node:
        node = SCHEMA["$defs"][node["$ref"].split("/")[-1]]
    return list(node["enum"])


def test_the_workflow_validates_against_the_package_schema():
    assert os.path.samefile(ROOT / "workflow/schemas/config.schema.yaml",
                            ROOT / "sgdstat/config.schema.yaml")


def test_model_enums_are_the_registry():
    from sgdstat.models.registry import names

    for node in (PROPS["synthetic"]["properties"]["model"],
                 PROPS["fit"]["properties"]["models"]["items"],
                 PROPS["posterior"]["properties"]["model"], PROPS["sbc"]["properties"]["model"]):
        assert node["$ref"] == "#/$defs/model"
        assert _enum(node) == list(names())


def test_other_enums_are_the_library_names():
    from sgdstat.data.dataset import WEIGHTS
    from sgdstat.data.synth import LIKELIHOOD_NOISE, NOISE_KINDS
    from sgdstat.fit.cbuild import ENGINES
    from sgdstat.fit.likelihood import KINDS
    from sgdstat.posterior.moves import MOVES
    from sgdstat.posterior.sbc_brdf import VARIANTS
    from sgdstat.posterior.scale import METHODS
    from sgdstat.validate import AXES

    fit, post, sbc = (PROPS[s]["properties"] for s in ("fit", "posterior", "sbc"))
    assert _enum(fit["likelihood"]) == list(KINDS)
    assert _enum(sbc["likelihood"]) == [k for k in KINDS if k.startswith("gaussian")]
    assert list(LIKELIHOOD_NOISE) == _enum(sbc["likelihood"])  # SBC simulates each kind's noise
    assert set(LIKELIHOOD_NOISE.values()) <= set(NOISE_KINDS)
    render = PROPS["render"]["properties"]
    assert _enum(fit["engine"]) == _enum(post["engine"]) == _enum(render["engine"]) == list(
        ENGINES)
    assert _enum(post["scale"]) == list(METHODS)
    assert _enum(post["moves"]) == list(MOVES)
    assert _enum(sbc["variants"]["items"]) == list(VARIANTS)
    assert _enum(PROPS["synthetic"]["properties"]["noise"]) == list(NOISE_KINDS)
    assert _enum(PROPS["data"]["properties"]["weights"]) == list(WEIGHTS)
    axis = PROPS["validate"]["properties"]["blocks"]["items"]["properties"]["axis"]
    assert _enum(axis) == list(AXES)


def test_lighting_enum_is_what_the_renderer_makes():
    from sgdstat.render.lighting import make_lighting

    for name in _enum(PROPS["render"]["properties"]["lighting"]):
        make_lighting(name)
    with pytest.raises(ValueError):
        make_lighting("studio")


def test_config_yaml_lists_every_default():
    config = yaml.safe_load((ROOT / "config/config.yaml").read_text())

    def plain(v):
        if isinstance(v, (dict, type(DEFAULTS))):
            return {k: plain(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [plain(x) for x in v]
        return v

    assert plain(config) == plain(DEFAULTS)


@pytest.mark.parametrize("function, argument, section, key", [
    ("sgdstat.data.dataset:Material.channel", "weights", "data", "weights"),
    ("sgdstat.fit.mle:fit_channel", "kind", "fit", "likelihood"),
    ("sgdstat.fit.mle:fit_channel", "subsample", "fit", "subsample"),
    ("sgdstat.fit.mle:fit_channel", "engine", "fit", "engine"),
    ("sgdstat.pipeline:fit_material", "subsample", "fit", "subsample"),
    ("sgdstat.posterior.sampler:sample_posterior", "n_sub", "posterior", "subsample"),
    ("sgdstat.posterior.sampler:sample_posterior", "scale", "posterior", "scale"),
    ("sgdstat.posterior.sampler:sample_posterior", "engine", "posterior", "engine"),
    ("sgdstat.posterior.sampler:sample_posterior", "exact_draws", "posterior", "exact_draws"),
    ("sgdstat.posterior.ensemble:SamplerConfig", "nwalkers", "posterior", "nwalkers"),
    ("sgdstat.posterior.ensemble:SamplerConfig", "max_steps", "posterior", "max_steps"),
    ("sgdstat.posterior.ensemble:SamplerConfig", "moves", "posterior", "moves"),
    ("sgdstat.posterior.diagnostics:ConvergenceCriteria", "min_tau_multiple", "posterior",
     "tau_factor"),
    ("sgdstat.posterior.diagnostics:ConvergenceCriteria", "ess_min", "posterior", "ess_min"),
    ("sgdstat.posterior.diagnostics:ConvergenceCriteria", "rhat_max", "posterior", "rhat_max"),
    ("sgdstat.data.synth:NoiseModel", "kind", "synthetic", "noise"),
    ("sgdstat.data.synth:NoiseModel", "sigma", "synthetic", "sigma"),
    ("sgdstat.render.compare:render_comparison", "resolution", "render", "size"),
    ("sgdstat.render.compare:render_comparison", "spp", "render", "spp"),
    ("sgdstat.render.compare:render_comparison", "engine", "render", "engine"),
    ("sgdstat.validate:validate_material", "level", "validate", "level"),
    ("sgdstat.export.idata:material_inference_data", "draws", "export", "draws"),
    ("sgdstat.posterior.sbc_brdf:run_variant", "model", "sbc", "model"),
])
def test_library_defaults_are_the_schema_defaults(function, argument, section, key):
    import importlib

    module, name = function.split(":")
    obj = importlib.import_module(module)
    for part in name.split("."):
        obj = getattr(obj, part)
    assert inspect.signature(obj).parameters[argument].default == DEFAULTS[section][key]


def test_command_line_defaults_are_the_schema_defaults():
    from sgdstat.cli import build_parser

    parse = build_parser().parse_args
    fit = parse(["fit", "f.binary", "--model", "ggx", "--out", "o.json"])
    assert (fit.likelihood, fit.subsample, fit.engine, fit.grazing_cut) == (
        DEFAULTS["fit"]["likelihood"], DEFAULTS["fit"]["subsample"], DEFAULTS["fit"]["engine"],
        DEFAULTS["data"]["grazing_cut_deg"])
    sample = parse(["sample", "f.binary", "--fit", "f.json", "--out", "d"])
    assert (sample.scale, sample.subsample) == (DEFAULTS["posterior"]["scale"],
                                                DEFAULTS["posterior"]["subsample"])
    synth = parse(["synth", "--material", "m", "--out", "o.binary"])
    assert (synth.model, synth.noise, synth.sigma, synth.dropout) == tuple(
        DEFAULTS["synthetic"][k] for k in ("model", "noise", "sigma", "dropout"))
    assert parse(["export", "--out", "d"]).draws == DEFAULTS["export"]["draws"]


def test_one_engine_vocabulary_and_the_old_name_points_to_the_new():
    from sgdstat.fit.cbuild import check_engine

    assert check_engine("symbolic", "fit") == "symbolic"
    for user in ("fit", "posterior"):
        with pytest.raises(ValueError, match=f"the {user} engine 'numpy' is now called "
                                             "'symbolic'"):
            check_engine("numpy", user)
        with pytest.raises(ValueError, match=f"unknown {user} engine 'fast'"):
            check_engine("fast", user)


def test_library_modules_do_not_import_the_workflow_glue():
    offenders = [str(p.relative_to(ROOT)) for p in (ROOT / "sgdstat").rglob("*.py")
                 if "workflow_config import" in p.read_text()
                 or "import sgdstat.workflow_config" in p.read_text()]
    assert offenders == []
