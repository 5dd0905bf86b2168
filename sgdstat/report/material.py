"""The per-material uncertainty report (``results/reports/<material>.html``).

:func:`load_material_inputs` reads the workflow files of one material into
:class:`MaterialInputs`; :func:`material_report` computes the plotted curves
(:mod:`sgdstat.predictive`), draws them (:mod:`sgdstat.report.figures`) and assembles one
self-contained page (:mod:`sgdstat.report.html`). Sections, in order:

1. warnings (a non-converged posterior channel, a failed fit), then the parameter table
   of each channel (ML, posterior median, 95% interval, published value, R-hat, ESS,
   tau) and the sampler diagnostics;
2. the honest scale (``n_eff``, the misfit model and its residual
   autocorrelation) and the exactness check of the sampler against the full-data density;
3. the model comparison (metrics of every model and of the published parameters);
4. incidence-plane lobes in cube root with the data, the SGD posterior-predictive band,
   the Beckmann and GGX fits and the published SGD;
5. Fresnel, G1 (exact against the approximation), residual maps, corner plots;
6. renders and Delta E maps (when the workflow rendered).

How to read it: ``docs/outputs.md``.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from sgdstat.evaluate import METRIC_NAMES, as_float, select_draws
from sgdstat.reference import CHANNELS, published_g1, published_params, published_sgd
from sgdstat.report import figures
from sgdstat.report.html import escape, figure, image_file, page, paragraph, table

__all__ = [
    "LOBE_ANGLES_DEG",
    "MaterialInputs",
    "theta_o_grid",
    "load_material_inputs",
    "parameter_table",
    "diagnostics_table",
    "scale_table",
    "exactness_table",
    "metrics_table",
    "material_report",
]

LOBE_ANGLES_DEG = (0.0, 20.0, 40.0, 60.0, 75.0)
"""Light polar angles of the incidence-plane lobe panels, degrees."""


@dataclass
class MaterialInputs:
    """The workflow files of one material, loaded.

    Attributes
    ----------
    material : sgdstat.dataset.Material
    fits : dict of str to dict
        Model name to fit JSON.
    summaries : dict of str to pandas.DataFrame
        Channel to posterior ``summary.csv`` (index ``parameter``).
    diagnostics : dict of str to dict
        Channel to ``diagnostics.json``.
    posteriors : dict of str to xarray.Dataset
        Channel to the ``posterior`` group of ``idata.nc`` (draws ``(chain, draw)``).
    g1 : dict of str to dict
        Channel to the G1 refit JSON.
    metrics : dict
        The metrics JSON.
    render_stats : pandas.DataFrame or None
        ``delta_e.csv`` rows of the material.
    render_images : Path or None
        Folder of the render PNGs.
    """

    material: object
    fits: dict
    summaries: dict
    diagnostics: dict
    posteriors: dict
    g1: dict
    metrics: dict
    render_stats: pd.DataFrame | None = None
    render_images: Path | None = None


def _read_json(path):
    with open(path) as fh:
        return json.load(fh)


def _by_channel(paths, what: str, material: str) -> dict:
    """Channel name of each ``.../<channel>/<file>`` or ``.../<channel>.json`` path."""
    out = {}
    for path in paths:
        path = Path(path)
        channel = path.stem if path.stem in CHANNELS else path.parent.name
        if channel not in CHANNELS:
            raise ValueError(f"material {material!r}: cannot tell the channel of {what} {path}")
        out[channel] = path
    missing = [c for c in CHANNELS if c not in out]
    if missing:
        raise ValueError(f"material {material!r}: no {what} for channels {missing}")
    return out


def load_material_inputs(data, *, fits: Iterable, idata: Iterable, summaries: Iterable,
                         diagnostics: Iterable, g1: Iterable, metrics, renders: Iterable = (),
                         render_images=None, name: str | None = None) -> MaterialInputs:
    """Read the files of one material's report.

    Parameters
    ----------
    data : path
        The MERL-format measurement.
    fits : iterable of paths
        Fit JSON per model.
    idata, summaries, diagnostics : iterables of paths
        ``results/posterior/{material}/{channel}/...`` per channel.
    g1 : iterable of paths
        ``results/g1/{material}/{channel}.json`` per channel.
    metrics : path
    renders : iterable of paths
        ``delta_e.csv`` (zero or one).
    render_images : path, optional
        The render images folder.
    name : str, optional
        Material name (default the data file stem).

    Returns
    -------
    MaterialInputs
    """
    from sgdstat.dataset import Material
    from sgdstat.posterior.summary import read_posterior

    material = Material.from_file(data, name=name)
    fit_map = {}
    for path in fits:
        fit = _read_json(path)
        fit_map[fit["model"]] = fit
    posteriors = {}
    for channel, path in _by_channel(idata, "idata.nc", material.name).items():
        posteriors[channel] = read_posterior(path)
    renders = list(renders)
    return MaterialInputs(
        material=material,
        fits=fit_map,
        summaries={c: pd.read_csv(p, index_col="parameter")
                   for c, p in _by_channel(summaries, "summary.csv", material.name).items()},
        diagnostics={c: _read_json(p)
                     for c, p in _by_channel(diagnostics, "diagnostics.json",
                                             material.name).items()},
        posteriors=posteriors,
        g1={c: _read_json(p) for c, p in _by_channel(g1, "G1 refit", material.name).items()},
        metrics=_read_json(metrics),
        render_stats=pd.concat([pd.read_csv(p) for p in renders]) if renders else None,
        render_images=None if render_images is None else Path(render_images),
    )


# ------------------------------------------------------------------- tables
def _inside(value: float, lo: float, hi: float) -> str:
    """``"yes"``/``"no"``: ``value`` in ``[lo, hi]``; ``""`` when it is not finite."""
    if not np.isfinite(value):
        return ""
    return "yes" if lo <= value <= hi else "no"


def _thresholds(diagnostics: Mapping) -> tuple[float, float]:
    """The R-hat bound and ESS minimum a run was judged by (``diagnostics.json``'s
    ``diagnostics``); files written before they were recorded get the defaults of
    :class:`~sgdstat.posterior.diagnostics.ConvergenceCriteria`."""
    from sgdstat.posterior.diagnostics import ConvergenceCriteria

    crit = ConvergenceCriteria()
    return (as_float(diagnostics.get("rhat_max", crit.rhat_max)),
            as_float(diagnostics.get("ess_min", crit.ess_min)))


def _with_derived(params: Mapping, wanted) -> dict:
    """``params`` plus the ``wanted`` derived quantities (``ModelSpec.derived``) that they
    determine: those of a model whose lobe parameters are all in ``params``."""
    from sgdstat.models.registry import MODELS

    out = dict(params)
    values = {k: as_float(v) for k, v in params.items()}
    for spec in MODELS.values():
        if all(n in params for n in spec.lobe_names):
            out.update({q: float(quantity(values)) for q, quantity in spec.derived.items()
                        if q in wanted and q not in out})
    return out


def parameter_table(fit_entry: Mapping, summary: pd.DataFrame, diagnostics: Mapping, *,
                    published: Mapping | None = None) -> pd.DataFrame:
    """One channel's parameters: ML, posterior summary, published value, diagnostics.

    Parameters
    ----------
    fit_entry : mapping
        The channel of the posterior model's fit JSON.
    summary : pandas.DataFrame
        ``summary.csv`` of the channel.
    diagnostics : mapping
        ``diagnostics.json`` of the channel.
    published : mapping, optional
        Published parameter values (rows ``in 95%`` are added).

    Returns
    -------
    pandas.DataFrame
        One row per quantity of ``summary`` (parameters, noise, derived ``K``): ``ML``
        (``K`` from the ML ``alpha, p``), ``median``, ``2.5%``, ``97.5%``, ``sd``,
        ``ML in 95%``; with ``published``: ``published`` and ``in 95%``; then ``n_eff``
        (the honest-scale effective samples of the parameter, ``pinned`` for a parameter
        held on its bound), ``R-hat``, ``ESS bulk``, ``ESS tail``, ``tau`` (steps; empty
        for derived and pinned quantities), and ``ok`` (R-hat and ESS within the
        thresholds met by a converged chain).
    """
    d = diagnostics["diagnostics"]
    rhat_max, ess_min = _thresholds(d)
    scale = diagnostics.get("scale", {})
    n_eff = scale.get("n_eff_params", {})
    pinned = set(scale.get("pinned", []))
    params = _with_derived(fit_entry["params"], summary.index)
    rows = []
    for name in summary.index:
        s = summary.loc[name]
        ml = as_float(params.get(name))
        row = {"parameter": name, "ML": ml, "median": s["median"],
               "2.5%": s["eti95_low"], "97.5%": s["eti95_high"], "sd": s["sd"],
               "ML in 95%": _inside(ml, s["eti95_low"], s["eti95_high"])}
        if published is not None:
            value = as_float(published.get(name))
            row["published"] = value
            row["in 95%"] = _inside(value, s["eti95_low"], s["eti95_high"])
        row["n_eff"] = "pinned" if name in pinned else as_float(n_eff.get(name))
        rhat = as_float(d["rhat"].get(name))
        bulk, tail = as_float(d["ess_bulk"].get(name)), as_float(d["ess_tail"].get(name))
        row.update({"R-hat": rhat, "ESS bulk": bulk, "ESS tail": tail,
                    "tau": as_float(d["tau"].get(name))})
        row["ok"] = not (rhat >= rhat_max or bulk <= ess_min or tail <= ess_min)
        rows.append(row)
    return pd.DataFrame(rows)


def diagnostics_table(diagnostics: Mapping[str, Mapping]) -> pd.DataFrame:
    """Sampler diagnostics, one row per channel.

    Returns
    -------
    pandas.DataFrame
        ``channel, converged, steps, walkers, burn, thin, acceptance, max R-hat,
        min ESS bulk, min ESS tail, max tau, steps / max tau, reason``.
    """
    rows = []
    for channel, rep in diagnostics.items():
        d = rep["diagnostics"]
        tau_max = max(d["tau"].values())
        rows.append({
            "channel": channel, "converged": bool(rep["converged"]), "steps": d["nsteps"],
            "walkers": d["nwalkers"], "burn": d["burn"], "thin": d["thin"],
            "acceptance": float(d["acceptance_mean"]), "max R-hat": max(d["rhat"].values()),
            "min ESS bulk": min(d["ess_bulk"].values()),
            "min ESS tail": min(d["ess_tail"].values()), "max tau": tau_max,
            "steps / max tau": d["nsteps"] / tau_max, "reason": rep["reason"],
        })
    return pd.DataFrame(rows)


def scale_table(diagnostics: Mapping[str, Mapping]) -> pd.DataFrame:
    """The honest scale of each channel.

    Returns
    -------
    pandas.DataFrame
        ``channel, method, n, n_eff, n_eff low, n_eff high, pinned, nugget`` and the
        misfit correlation lengths ``L theta_h, L theta_d, L phi_d`` (bins), ``n_sub``
        (samples of the accepted run's subsample) and ``runs``.
    """
    rows = []
    for channel, rep in diagnostics.items():
        sc = rep["scale"]
        misfit = sc.get("misfit") or {}
        lengths = misfit.get("lengths") or [np.nan] * 3
        low, high = sc.get("n_eff_range", [np.nan, np.nan])
        rows.append({"channel": channel, "method": sc["method"], "n": sc["n"],
                     "n_eff": sc["n_eff"], "n_eff low": low, "n_eff high": high,
                     "pinned": ", ".join(sc.get("pinned", [])) or "-",
                     "nugget": as_float(misfit.get("nugget")), "L theta_h": lengths[0],
                     "L theta_d": lengths[1], "L phi_d": lengths[2], "n_sub": rep["n_sub"],
                     "runs": rep.get("attempts", 1)})
    return pd.DataFrame(rows)


def exactness_table(diagnostics: Mapping[str, Mapping]) -> pd.DataFrame:
    """The exactness check of each channel (:mod:`sgdstat.posterior.exactness`).

    Returns
    -------
    pandas.DataFrame
        ``channel, draws, sd (nats), max deviation (nats), ESS fraction, ML gap,
        median gap, Gaussian median gap, exact`` (``exact`` False flags the row).
    """
    rows = []
    for channel, rep in diagnostics.items():
        ex = rep.get("exactness") or {}
        rows.append({"channel": channel, "draws": ex.get("ndraws"),
                     "sd (nats)": as_float(ex.get("sd")),
                     "max deviation (nats)": as_float(ex.get("max_dev")),
                     "ESS fraction": as_float(ex.get("ess_fraction")),
                     "ML gap": as_float(ex.get("ml_gap")),
                     "median gap": as_float(ex.get("gap_median")),
                     "Gaussian median gap": as_float(ex.get("gap_expected")),
                     "exact": bool(ex.get("passed", False))})
    return pd.DataFrame(rows)


def metrics_table(metrics: Mapping) -> pd.DataFrame:
    """Metrics of every model (and of the published SGD), one row per channel and model.

    Returns
    -------
    pandas.DataFrame
        ``channel, model``, :data:`sgdstat.evaluate.METRIC_NAMES`, ``loglike``,
        ``n_params``, ``bic``, ``fit status``; the published SGD appears as model
        ``published sgd`` (status ``not fitted``).
    """
    rows = []
    for channel, ch in metrics["channels"].items():
        entries = dict(ch["models"])
        if ch.get("published"):
            entries["published sgd"] = {**ch["published"], "status": "not fitted"}
        for model, m in entries.items():
            row = {"channel": channel, "model": model}
            row.update({k: as_float(m[k]) for k in (*METRIC_NAMES, "loglike", "bic")})
            row["n_params"] = m["n_params"]
            row["fit status"] = m["status"]
            rows.append(row)
    return pd.DataFrame(rows)


# ------------------------------------------------------------------- curves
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


def _lobe_panels(inputs: MaterialInputs, *, kind, angles_deg, n_draws, seed, posterior_model):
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
                    params = get_distribution(model).param_names
                    p = {k: as_float(fit["channels"][channel]["params"][k]) for k in params}
                    cur[model] = brdf(model, p, th, td, pd_)
            if published:
                cur["published"] = brdf("sgd", published_params(material.name, channel),
                                        th, td, pd_)
            panels[channel][ti] = cur
    return panels


def _g1_curves(inputs: MaterialInputs):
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


def _residual_maps(inputs: MaterialInputs, data_config, posterior_model):
    from sgdstat.dataset import channel_kwargs
    from sgdstat.models.cook_torrance import brdf
    from sgdstat.models.distributions import get_distribution
    from sgdstat.predictive import residual_map

    names = get_distribution(posterior_model).param_names
    maps = {}
    for channel in CHANNELS:
        cd = inputs.material.channel(channel, **channel_kwargs(data_config or {}))
        params = inputs.fits[posterior_model]["channels"][channel]["params"]
        f = brdf(posterior_model, {k: as_float(params[k]) for k in names}, cd.theta_h,
                 cd.theta_d, cd.phi_d)
        maps[channel] = residual_map(cd.i, cd.j, np.cbrt(cd.value) - np.cbrt(f),
                                     cd.dims[:2])
    return maps


def _fresnel_bands(inputs: MaterialInputs, theta_d, n_draws, seed):
    from sgdstat.predictive import fresnel_quantiles

    return {ch: fresnel_quantiles(select_draws(inputs.posteriors[ch], ("F0", "F1"), n_draws,
                                               seed + c), theta_d)
            for c, ch in enumerate(CHANNELS)}


# ------------------------------------------------------------------- page
def _warnings(inputs: MaterialInputs) -> list[str]:
    out = []
    for channel in CHANNELS:
        rep = inputs.diagnostics[channel]
        if not rep["converged"]:
            out.append(f"Posterior of channel {channel} NOT CONVERGED: {rep['reason']}. "
                       "Its intervals are not reliable.")
    for model, fit in inputs.fits.items():
        for channel, entry in fit["channels"].items():
            if not entry["success"]:
                out.append(f"{model} fit of channel {channel} did not converge "
                           f"(IPOPT status {entry['status']}).")
            if entry.get("hessian_pd") is False:
                out.append(f"{model} fit of channel {channel}: the Hessian is not positive "
                           "definite (Laplace standard errors are not valid).")
    return out


def _deg(cut) -> str:
    return "none" if cut is None else f"{cut:g} deg"


def material_report(inputs: MaterialInputs, *, data_config: Mapping | None = None,
                    posterior_model: str = "sgd", source: str = "",
                    angles_deg=LOBE_ANGLES_DEG, n_draws: int = 200, corner_samples: int = 4000,
                    seed: int = 0) -> str:
    """The HTML page of one material.

    Parameters
    ----------
    inputs : MaterialInputs
    data_config : mapping, optional
        The ``data`` config section (cuts) of the fits.
    posterior_model : str
        The sampled model (its fit is the ML point of the tables).
    source : str
        Data source label (``synthetic`` or ``merl``) shown in the header.
    angles_deg : sequence of float
        Light angles of the lobe panels, degrees.
    n_draws : int
        Posterior draws of the predictive bands (a seeded subset).
    corner_samples : int
        At most this many draws in each corner plot.
    seed : int
        Seed of the draw subsets and of the predictive noise.

    Returns
    -------
    str
        A complete HTML document.
    """
    from sgdstat.dataset import channel_kwargs
    from sgdstat.models.registry import get_model

    material = inputs.material
    spec, sgd = get_model(posterior_model), get_model("sgd")  # sgd: the published table's
    if posterior_model not in inputs.fits:
        raise ValueError(f"material {material.name!r}: no {posterior_model} fit for the report")
    fit = inputs.fits[posterior_model]
    kind = fit["kind"]
    published = bool(inputs.metrics.get("published", False))
    cuts = channel_kwargs(data_config or {})
    cut = cuts["grazing_cut_deg"]

    warn = _warnings(inputs)
    n_samples = {c: inputs.metrics["channels"][c]["n_samples"] for c in CHANNELS}
    intro = [paragraph(
        f"Source: {source or 'unknown'}; grid {' x '.join(map(str, material.dims))}; "
        f"likelihood {kind}; cuts: grazing {_deg(cuts['grazing_cut_deg'])}, theta_d "
        f"{_deg(cuts['theta_d_cut_deg'])}, weights {cuts['weights']}; fitted samples "
        + ", ".join(f"{c} {n}" for c, n in n_samples.items())
        + f". Posterior model: {posterior_model}. Published in Bagher et al. 2012: "
        + ("yes" if published else "no") + "."
    )]
    if warn:
        intro.append('<div class="note flag">' + "<br>".join(escape(w) for w in warn) + "</div>")
    else:
        intro.append(paragraph("All posterior channels converged and all fits succeeded.",
                               cls="ok"))

    sections = []
    params_parts = [paragraph(
        "ML: maximum likelihood. Median and 2.5% / 97.5%: posterior median and 95% "
        "equal-tailed credible interval. R-hat (split, rank-normalised), bulk and tail "
        "ESS, tau (integrated autocorrelation time, steps). Red rows miss the run's R-hat "
        "bound or ESS minimum (stated under each channel). K is derived from alpha and p. "
        "'ML in 95%' says whether the ML point lies in the interval; with a weak prior it "
        "should, and many 'no' point to "
        "a posterior centred away from the full-data likelihood (e.g. by the sampler's "
        "subsample).")]
    for channel in CHANNELS:
        pub = None
        if published:
            t = published_sgd()
            row = t[(t["material"] == material.name) & (t["channel"] == channel)].iloc[0]
            pub = {k: float(row[k]) for k in (*sgd.param_names, *sgd.derived)}
        rep = inputs.diagnostics[channel]
        status = "converged" if rep["converged"] else f"NOT CONVERGED: {rep['reason']}"
        rhat_max, ess_min = _thresholds(rep["diagnostics"])
        params_parts.append(f"<h3>{escape(channel)} ({escape(status)})</h3>")
        params_parts.append(paragraph(f"Thresholds: R-hat < {rhat_max:.4g}, bulk and tail "
                                      f"ESS > {ess_min:g}."))
        params_parts.append(table(parameter_table(fit["channels"][channel],
                                                  inputs.summaries[channel], rep,
                                                  published=pub), flag_column="ok"))
    params_parts.append("<h3>Sampler diagnostics</h3>")
    params_parts.append(table(diagnostics_table(inputs.diagnostics), flag_column="converged"))
    sections.append(("Parameters and diagnostics", params_parts))

    curves = {c: rep["scale"]["misfit"]["autocorrelation"]
              for c, rep in inputs.diagnostics.items() if rep["scale"].get("misfit")}
    sections.append(("Honest scale and exactness", [
        paragraph("The model cannot represent these measurements exactly, and the fit's "
                  "residuals are smooth over the MERL grid, so the i.i.d. likelihood "
                  "overstates the information in n samples. The residuals are modelled as "
                  "a field with a local scale and a separable exponential correlation "
                  "(lengths in bins, and an uncorrelated nugget share), fitted to their "
                  "autocorrelation (figure) and corrected for what the fit absorbs. The "
                  "posterior's likelihood is adjusted so that its covariance is the "
                  "sandwich covariance of the fit under that misfit; n_eff summarises the "
                  "widening (the i.i.d. posterior of n_eff samples has the same volume; "
                  "its range comes from the misfit model fitted to each half of the grid "
                  "along theta_d). Parameters the fit left on a bound are pinned there. "
                  "n_sub: the stratified subsample the sampler evaluated, corrected by a "
                  "control variate to all samples."),
        table(scale_table(inputs.diagnostics)),
        *([figure(figures.residual_autocorrelation(curves),
                  "Residual autocorrelation along each grid axis (points) and the misfit "
                  "model fitted to it (lines).")] if curves else []),
        paragraph("Exactness: the full-data density the posterior names, evaluated at draws "
                  "spread over the chain, against the sampler's subsample density. sd and "
                  "max deviation of their difference (nats), and the likelihood gap of the "
                  "draws to the maximum-likelihood fit (the fit should beat every draw; "
                  "for a Gaussian posterior the median gap is the 'Gaussian median gap'). "
                  "A red row failed the check: the channel was sampled again with a larger "
                  "subsample, and is flagged if it still fails."),
        table(exactness_table(inputs.diagnostics), flag_column="exact"),
    ]))

    sections.append(("Model comparison", [
        paragraph("Metrics on the fitted samples (lower is better; loglike higher is "
                  "better): cbrt_rms = RMS of cbrt(data) - cbrt(model); cosine_l2 = Ngan et "
                  "al. 2005; log_rms = Löw et al. 2012; BIC = n_params ln(n) - 2 loglike."
                  + (" 'published sgd' is the paper's parameters on this data (noise "
                     "profiled)." if published else "")),
        table(metrics_table(inputs.metrics)),
    ]))

    panels = _lobe_panels(inputs, kind=kind, angles_deg=angles_deg, n_draws=n_draws,
                          seed=seed, posterior_model=posterior_model)
    sections.append(("Incidence-plane lobes", [figure(
        figures.lobes(panels, cut_deg=cut),
        f"Cube-root BRDF in the incidence plane, light at theta_i = "
        f"{', '.join(f'{a:g}' for a in angles_deg)} deg (columns), R, G, B (rows). Dots: "
        "data (nearest MERL bin). Light band: SGD posterior predictive 95% (noise "
        f"included, {n_draws} draws); dark band: SGD BRDF 95% credible band; line: "
        "predictive median. Dashed: Beckmann, dash-dot: GGX (ML)"
        + ("; dotted: published SGD" if published else "")
        + (f". Grey: beyond the {cut:g} deg grazing cut (not fitted)." if cut else "."),
    )]))

    theta_d = np.linspace(0.0, 90.0, 91)
    sections.append(("Fresnel", [figure(
        figures.fresnel_bands(theta_d, _fresnel_bands(inputs, np.radians(theta_d), n_draws,
                                                      seed)),
        "Seed Fresnel F(theta_d) = F0 + (1 - F0)(1 - cos)^5 - F1 cos: posterior median and "
        "95% band per channel.")]))

    g1_parts = [figure(
        figures.g1_bands(_g1_curves(inputs)),
        "Exact SGD G1 at the ML (alpha, p) (black), the exact G1's 95% band over the "
        "posterior (grey), and the refitted approximation's 95% band and median (colour)"
        + ("; dotted: the published approximation" if published else "")
        + ". The x axis is the angle to grazing on a log scale.")]
    g1_rows = []
    for channel in CHANNELS:
        g = inputs.g1[channel]
        row = {"channel": channel}
        for q in ("lambda", "c", "k", "theta0", "max_err"):
            iv = g["intervals"][q]
            row[f"{q} (ML)"] = as_float(g["point"][q])
            row[f"{q} 95%"] = f"[{as_float(iv['lower']):.4g}, {as_float(iv['upper']):.4g}]"
        row["draws"] = g["n_draws"]
        g1_rows.append(row)
    g1_parts.append(table(pd.DataFrame(g1_rows)))
    sections.append(("Shadowing G1", g1_parts))

    sections.append(("Residual maps", [figure(
        figures.residual_maps(_residual_maps(inputs, data_config, posterior_model)),
        f"Mean cube-root residual of the ML {posterior_model} fit per (theta_h, theta_d) "
        "bin, averaged over phi_d (fitted samples only; white: no sample). Structure "
        "means a systematic misfit.")]))

    corner_parts = []
    names = [n for n in inputs.summaries[CHANNELS[0]].index if n not in spec.derived]
    for c, channel in enumerate(CHANNELS):
        draws = select_draws(inputs.posteriors[channel], names, corner_samples, seed + c)
        truths = [as_float(fit["channels"][channel]["params"].get(n)) for n in names]
        corner_parts.append(figure(
            figures.corner_plot(np.column_stack([draws[n] for n in names]), names,
                                truths=truths),
            f"{channel}: posterior draws (2.5%, 50%, 97.5% quantiles dashed); blue lines: "
            "ML point.", dpi=80))
    sections.append(("Corner plots", corner_parts))

    if inputs.render_stats is not None:
        render_parts = [table(inputs.render_stats)]
        folder = inputs.render_images
        if folder is not None and folder.is_dir():
            pngs = sorted(folder.glob("*.png"))
            plain = [p for p in pngs if not p.stem.endswith("_delta_e")]
            plain.sort(key=lambda p: (p.stem != "data", p.stem))
            render_parts += [image_file(p, p.stem) for p in plain]
            render_parts.append("<br>")
            render_parts += [image_file(p, p.stem.replace("_delta_e", ": CIEDE2000"))
                             for p in pngs if p.stem.endswith("_delta_e")]
        sections.append(("Renders", render_parts))

    return page(f"sgdstat report: {material.name}", sections, intro="\n".join(intro))
