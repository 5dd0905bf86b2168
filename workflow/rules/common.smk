# Configuration validation, material discovery, input functions and targets.
import hashlib
import re
from pathlib import Path

from snakemake.utils import validate

from sgdstat.models.registry import get_model, names as model_names

validate(config, schema="../schemas/config.schema.yaml")

CHANNELS = ["red", "green", "blue"]
PUBLISHED_MATERIALS = None


def published_materials():
    """Material names of the published table (read lazily: sgdstat must be installed)."""
    global PUBLISHED_MATERIALS
    if PUBLISHED_MATERIALS is None:
        from sgdstat.data.reference import published_materials as _pm

        PUBLISHED_MATERIALS = _pm()
    return PUBLISHED_MATERIALS


def _materials():
    """Resolve `materials` against the data source, with messages that name the problem."""
    chosen = config["materials"]
    if config["source"] == "merl":
        folder = Path(config["merl_dir"]).expanduser()
        if not config["merl_dir"] or not folder.is_dir():
            raise ValueError(
                f"config: source is 'merl' but merl_dir={config['merl_dir']!r} is not a folder"
            )
        found = sorted(p.stem for p in folder.glob("*.binary"))
        if chosen == "all":
            if not found:
                raise ValueError(f"config: no .binary files in merl_dir={str(folder)!r}")
            return found
        missing = [m for m in chosen if m not in found]
        if missing:
            raise ValueError(
                f"config: materials {missing} have no <name>.binary in merl_dir={str(folder)!r}"
            )
        return list(chosen)
    if chosen == "all":
        return published_materials()
    unknown = [m for m in chosen if m not in published_materials()]
    if unknown:
        raise ValueError(
            f"config: source 'synthetic' needs materials of the published table; unknown: {unknown}"
        )
    return list(chosen)


MATERIALS = _materials()
FIT_MODELS = config["fit"]["models"]
POSTERIOR_MODEL = config["posterior"]["model"]
# models fitted to every material: those compared in the tables, and the posterior's start
FITTED_MODELS = list(dict.fromkeys([*FIT_MODELS, POSTERIOR_MODEL]))


wildcard_constraints:
    material="|".join(re.escape(m) for m in sorted(MATERIALS)),
    channel="red|green|blue",
    model="|".join(model_names()),


# Depth first: among the jobs that are ready, Snakemake starts those of the later stages
# first, so about as many materials as cores are in flight. Reports appear as the run
# goes (an interrupted run leaves whole materials), and fewer jobs wait with their inputs
# present: Snakemake checks the input files of every waiting job each time it selects
# jobs, and breadth first its main process used 14% of a core during the 100-material
# benchmark (the effect of this order on that is not measured).
PRIORITY = {
    "synthesise": 0,
    "check_data": 10,
    "fit": 20,
    "metrics": 25,
    "posterior": 30,
    "g1_refit": 40,
    "render": 50,
    "export": 55,
    "report": 60,
}


def material_seed(base, material):
    """A seed derived from a base seed and the material name (stable across runs)."""
    digest = hashlib.sha256(f"{base}:{material}".encode()).hexdigest()
    return int(digest[:8], 16)


def measurement(wildcards):
    """Path of the MERL-format file of a material."""
    if config["source"] == "merl":
        return str(Path(config["merl_dir"]).expanduser() / f"{wildcards.material}.binary")
    return f"results/data/{wildcards.material}.binary"


def per_channel(name):
    """The files ``results/posterior/{material}/<channel>/<name>`` of every channel."""
    return expand(f"results/posterior/{{{{material}}}}/{{channel}}/{name}", channel=CHANNELS)


def channel_seeds(section):
    """Input function: one seed per channel, derived from ``config[section]["seed"]``."""
    return lambda wc: [
        material_seed(config[section]["seed"], f"{wc.material}/{channel}") for channel in CHANNELS
    ]


MITSUBA_MODELS = [m for m in FITTED_MODELS if get_model(m).mitsuba]


def export_outputs(materials):
    """The export files of the default run (bbm needs the G1 refits of the posterior)."""
    targets = expand("results/export/{material}/{material}.idata.nc", material=materials)
    targets += expand(
        "results/export/{material}/{material}_{model}.xml",
        material=materials,
        model=MITSUBA_MODELS,
    )
    if get_model(POSTERIOR_MODEL).g1_approximation:
        targets += expand("results/export/{material}/{material}.fit", material=materials)
    return targets


def vs_published_table():
    """``vs_published.csv`` when a material is in the published table, else nothing."""
    if any(m in published_materials() for m in MATERIALS):
        return ["results/tables/vs_published.csv"]
    return []


def all_outputs():
    """Every final target of the default run."""
    targets = [
        "results/tables/sgd_params.csv",
        "results/tables/g1_params.csv",
        "results/tables/model_comparison.csv",
        "results/tables/g1_vs_published.csv",
        "results/index.html",
    ]
    targets += [f"results/tables/{m}_params.csv" for m in FIT_MODELS if m != "sgd"]
    targets += vs_published_table()
    targets += expand("results/reports/{material}.html", material=MATERIALS)
    targets += export_outputs(MATERIALS)
    return targets


def render_stats(materials):
    """Delta E statistics of the renders (empty when rendering is disabled)."""
    if not config["render"]["enabled"]:
        return []
    return expand("results/renders/{material}/delta_e.csv", material=materials)


def render_images(materials):
    """Render image folders (empty when rendering is disabled)."""
    if not config["render"]["enabled"]:
        return []
    return expand("results/renders/{material}/images", material=materials)


def table_inputs(wildcards):
    return {
        "fits": expand(
            "results/fits/{model}/{material}.json", model=FIT_MODELS, material=MATERIALS
        ),
        "summaries": expand(
            "results/posterior/{material}/{channel}/summary.csv",
            material=MATERIALS,
            channel=CHANNELS,
        ),
        "diagnostics": expand(
            "results/posterior/{material}/{channel}/diagnostics.json",
            material=MATERIALS,
            channel=CHANNELS,
        ),
        "g1": expand("results/g1/{material}/{channel}.json", material=MATERIALS, channel=CHANNELS),
        "metrics": expand("results/metrics/{material}.json", material=MATERIALS),
        "renders": render_stats(MATERIALS),
    }
