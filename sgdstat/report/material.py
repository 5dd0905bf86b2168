"""The per-material uncertainty report (``results/reports/<material>.html``).

:func:`sgdstat.report.inputs.load_material_inputs` reads the workflow files of one
material; :func:`material_report` builds one section per function from the tables
(:mod:`sgdstat.report.material_tables`) and the curves (:mod:`sgdstat.report.curves`),
draws them (:mod:`sgdstat.report.figures`) and assembles one self-contained page
(:mod:`sgdstat.report.html`). Sections, in order:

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

from collections.abc import Mapping

import numpy as np
import pandas as pd

from sgdstat.data.reference import CHANNELS, published_sgd
from sgdstat.posterior.summary import select_draws
from sgdstat.report import figures
from sgdstat.report.curves import fresnel_bands, g1_curves, lobe_panels, residual_maps
from sgdstat.report.html import escape, figure, image_file, page, paragraph, table
from sgdstat.report.inputs import MaterialInputs
from sgdstat.report.material_tables import (
    diagnostics_table,
    exactness_table,
    metrics_table,
    parameter_table,
    run_thresholds,
    scale_table,
)
from sgdstat.results import FitFile, as_float

__all__ = ["LOBE_ANGLES_DEG", "material_report"]

LOBE_ANGLES_DEG = (0.0, 20.0, 40.0, 60.0, 75.0)
"""Light polar angles of the incidence-plane lobe panels, degrees."""


def _warnings(inputs: MaterialInputs) -> list[str]:
    out = []
    for channel in CHANNELS:
        rep = inputs.diagnostics[channel]
        if not rep["converged"]:
            out.append(f"Posterior of channel {channel} NOT CONVERGED: {rep['reason']}. "
                       "Its intervals are not reliable.")
    for model, fit in inputs.fits.items():
        fit = FitFile.of(fit)
        for channel in fit.channels:
            entry = fit.entry(channel)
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
    from sgdstat.data.dataset import channel_kwargs
    from sgdstat.models.registry import get_model

    material = inputs.material
    spec, sgd = get_model(posterior_model), get_model("sgd")  # sgd: the published table's
    if posterior_model not in inputs.fits:
        raise ValueError(f"material {material.name!r}: no {posterior_model} fit for the report")
    fit = FitFile.of(inputs.fits[posterior_model])
    kind = fit.kind
    published = bool(inputs.metrics.get("published", False))
    cuts = channel_kwargs(data_config or {})
    cut = cuts["grazing_cut_deg"]

    sections = [
        _parameters_section(inputs, fit, published, sgd),
        _scale_section(inputs),
        _comparison_section(inputs, published),
        _lobes_section(inputs, kind=kind, angles_deg=angles_deg, n_draws=n_draws, seed=seed,
                       posterior_model=posterior_model, cut=cut, published=published),
        _fresnel_section(inputs, n_draws, seed),
        _g1_section(inputs, published),
        _residuals_section(inputs, data_config, posterior_model),
        _corner_section(inputs, fit, spec, corner_samples, seed),
    ]
    if inputs.render_stats is not None:
        sections.append(_renders_section(inputs))
    return page(f"sgdstat report: {material.name}", sections,
                intro=_intro(inputs, source, kind, cuts, posterior_model, published))


def _intro(inputs, source, kind, cuts, posterior_model, published) -> str:
    material = inputs.material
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
    return "\n".join(intro)


def _parameters_section(inputs, fit, published, sgd):
    material = inputs.material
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
        rhat_max, ess_min = run_thresholds(rep["diagnostics"])
        params_parts.append(f"<h3>{escape(channel)} ({escape(status)})</h3>")
        params_parts.append(paragraph(f"Thresholds: R-hat < {rhat_max:.4g}, bulk and tail "
                                      f"ESS > {ess_min:g}."))
        params_parts.append(table(parameter_table(fit.entry(channel),
                                                  inputs.summaries[channel], rep,
                                                  published=pub), flag_column="ok"))
    params_parts.append("<h3>Sampler diagnostics</h3>")
    params_parts.append(table(diagnostics_table(inputs.diagnostics), flag_column="converged"))
    return ("Parameters and diagnostics", params_parts)


def _scale_section(inputs):
    curves = {c: rep["scale"]["misfit"]["autocorrelation"]
              for c, rep in inputs.diagnostics.items() if rep["scale"].get("misfit")}
    return ("Honest scale and exactness", [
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
    ])


def _comparison_section(inputs, published):
    return ("Model comparison", [
        paragraph("Metrics on the fitted samples (lower is better; loglike higher is "
                  "better): cbrt_rms = RMS of cbrt(data) - cbrt(model); cosine_l2 = Ngan et "
                  "al. 2005; log_rms = Löw et al. 2012; BIC = n_params ln(n) - 2 loglike."
                  + (" 'published sgd' is the paper's parameters on this data (noise "
                     "profiled)." if published else "")),
        table(metrics_table(inputs.metrics)),
    ])


def _lobes_section(inputs, *, kind, angles_deg, n_draws, seed, posterior_model, cut, published):
    panels = lobe_panels(inputs, kind=kind, angles_deg=angles_deg, n_draws=n_draws, seed=seed,
                         posterior_model=posterior_model)
    return ("Incidence-plane lobes", [figure(
        figures.lobes(panels, cut_deg=cut),
        f"Cube-root BRDF in the incidence plane, light at theta_i = "
        f"{', '.join(f'{a:g}' for a in angles_deg)} deg (columns), R, G, B (rows). Dots: "
        "data (nearest MERL bin). Light band: SGD posterior predictive 95% (noise "
        f"included, {n_draws} draws); dark band: SGD BRDF 95% credible band; line: "
        "predictive median. Dashed: Beckmann, dash-dot: GGX (ML)"
        + ("; dotted: published SGD" if published else "")
        + (f". Grey: beyond the {cut:g} deg grazing cut (not fitted)." if cut else "."),
    )])


def _fresnel_section(inputs, n_draws, seed):
    theta_d = np.linspace(0.0, 90.0, 91)
    return ("Fresnel", [figure(
        figures.fresnel_bands(theta_d, fresnel_bands(inputs, np.radians(theta_d), n_draws,
                                                      seed)),
        "Seed Fresnel F(theta_d) = F0 + (1 - F0)(1 - cos)^5 - F1 cos: posterior median and "
        "95% band per channel.")])


def _g1_section(inputs, published):
    g1_parts = [figure(
        figures.g1_bands(g1_curves(inputs)),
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
    return ("Shadowing G1", g1_parts)


def _residuals_section(inputs, data_config, posterior_model):
    return ("Residual maps", [figure(
        figures.residual_maps(residual_maps(inputs, data_config, posterior_model)),
        f"Mean cube-root residual of the ML {posterior_model} fit per (theta_h, theta_d) "
        "bin, averaged over phi_d (fitted samples only; white: no sample). Structure "
        "means a systematic misfit.")])


def _corner_section(inputs, fit, spec, corner_samples, seed):
    corner_parts = []
    names = [n for n in inputs.summaries[CHANNELS[0]].index if n not in spec.derived]
    for c, channel in enumerate(CHANNELS):
        draws = select_draws(inputs.posteriors[channel], names, corner_samples, seed + c)
        ml = fit.params(channel)
        truths = [ml.get(n, np.nan) for n in names]
        corner_parts.append(figure(
            figures.corner_plot(np.column_stack([draws[n] for n in names]), names,
                                truths=truths),
            f"{channel}: posterior draws (2.5%, 50%, 97.5% quantiles dashed); blue lines: "
            "ML point.", dpi=80))
    return ("Corner plots", corner_parts)


def _renders_section(inputs):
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
    return ("Renders", render_parts)
