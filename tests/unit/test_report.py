"""Per-material report and index page.

Fast tests check the report's tables and flags and the index page on small hand-written
inputs. The slow tests build a whole report from workflow files that the library writes
for a tiny synthetic material (fits, posterior files, G1 refits, metrics, renders): the
SGD "fit" holds the generating parameters with the noise at its ML value and the
posterior draws are a perturbation of them; the Beckmann and GGX fits are real IPOPT
fits. The green channel's diagnostics are computed with an unreachable chain length
criterion, so it is the non-converged channel. (The full report draws 3 corner plots
and 15 lobe panels, about a minute on a loaded machine.)
"""

from __future__ import annotations

import base64
import json
import math
import re

import numpy as np
import pandas as pd
import pytest

from sgdstat.data.dataset import Material
from sgdstat.data.merl_io import write_merl
from sgdstat.data.reference import CHANNELS, published_params
from sgdstat.data.synth import NoiseModel, synthesize
from sgdstat.evaluate import evaluate_material
from sgdstat.fit import FitResult, Likelihood
from sgdstat.g1fit import g1_band_theta, g1_posterior_refit, theta_grid
from sgdstat.models.sgd import sgd_K
from sgdstat.pipeline import fit_material
from sgdstat.posterior.density import Coordinates
from sgdstat.posterior.diagnostics import ConvergenceCriteria, diagnose
from sgdstat.posterior.scale import honest_scale
from sgdstat.posterior.summary import add_derived, posterior_table, to_inference_data
from sgdstat.render.compare import save_heatmap, save_image
from sgdstat.report.html import table
from sgdstat.report.index import index_page, index_rows
from sgdstat.report.inputs import load_material_inputs
from sgdstat.report.material import material_report
from sgdstat.report.material_tables import diagnostics_table, parameter_table
from sgdstat.tables import build_tables, load_inputs

NAME = "green-plastic"
DATA = {"grazing_cut_deg": 80.0}
NOT_CONVERGED = "green"


# ---------------------------------------------------------------- fast: tables, flags
def _diag(converged, rhat_alpha=1.001):
    names = ["rho_d", "alpha", "sigma"]
    return {"converged": converged,
            "reason": "converged" if converged else "R-hat alpha=1.05 < 1.01",
            "diagnostics": {"names": names, "nsteps": 2000, "nwalkers": 16, "burn": 100,
                            "thin": 5, "acceptance_mean": 0.4,
                            "tau": {"rho_d": 20.0, "alpha": 40.0, "sigma": 10.0},
                            "rhat": {"rho_d": 1.001, "alpha": rhat_alpha, "sigma": 1.0},
                            "ess_bulk": {"rho_d": 900.0, "alpha": 800.0, "sigma": 1000.0},
                            "ess_tail": {"rho_d": 950.0, "alpha": 850.0, "sigma": 990.0}},
            "scale": {"method": "sandwich", "n": 100, "n_eff": 40.0, "n_eff_range": [30.0, 50.0],
                      "n_eff_params": {"rho_d": 20.0, "alpha": 60.0}, "pinned": [],
                      "temper": 1.0, "misfit": None},
            "n_sub": 100}


def test_parameter_table_rows_and_flags():
    summary = pd.DataFrame(
        {"median": [0.1, 0.002, 0.03, 150.0], "mean": 0.0, "sd": [0.01, 1e-4, 1e-3, 5.0],
         "eti95_low": [0.08, 0.0018, 0.028, 140.0], "eti95_high": [0.12, 0.0022, 0.032, 160.0]},
        index=pd.Index(["rho_d", "alpha", "sigma", "K"], name="parameter"))
    entry = {"params": {"rho_d": 0.11, "alpha": 0.0021, "sigma": 0.031}}
    with_p = parameter_table({"params": {**entry["params"], "p": 0.7}}, summary,
                             _diag(True)).set_index("parameter")
    assert with_p.loc["K", "ML"] == pytest.approx(float(sgd_K(0.0021, 0.7)), rel=1e-12)
    assert with_p.loc["K", "ML in 95%"] == "no"  # sgd_K(0.0021, 0.7) is far above 160
    t = parameter_table(entry, summary, _diag(False, rhat_alpha=1.05),
                        published={"rho_d": 0.2, "alpha": 0.002, "K": 155.0}).set_index(
        "parameter")
    assert t.loc["alpha", "2.5%"] == 0.0018 and t.loc["K", "97.5%"] == 160.0
    assert t.loc["rho_d", "ML"] == 0.11 and math.isnan(t.loc["K", "ML"])  # no p in the fit
    assert list(t["ML in 95%"]) == ["yes", "yes", "yes", ""]
    assert t.loc["rho_d", "in 95%"] == "no" and t.loc["alpha", "in 95%"] == "yes"
    assert t.loc["sigma", "in 95%"] == ""  # not published
    assert t.loc["alpha", "R-hat"] == 1.05 and t.loc["alpha", "tau"] == 40.0
    assert list(t["ok"]) == [True, False, True, True]  # K has no chain diagnostics
    # the bounds a run recorded in diagnostics.json decide the flags, not the defaults
    d = _diag(True, rhat_alpha=1.015)  # alpha's bulk ESS is 800: not above the default
    assert list(parameter_table(entry, summary, d)["ok"]) == [True, False, True, True]
    d["diagnostics"].update(rhat_max=1.02, ess_min=799.0)
    assert list(parameter_table(entry, summary, d)["ok"]) == [True, True, True, True]
    d["diagnostics"].update(rhat_max=1.01)
    assert list(parameter_table(entry, summary, d)["ok"]) == [True, False, True, True]


def test_diagnostics_table_flags_the_non_converged_channel():
    reps = {"red": _diag(True), "green": _diag(False), "blue": _diag(True)}
    t = diagnostics_table(reps)
    assert list(t["converged"]) == [True, False, True]
    assert t.loc[1, "max R-hat"] == 1.001 and t.loc[1, "min ESS bulk"] == 800.0
    assert t.loc[1, "steps / max tau"] == 2000 / 40.0
    html = table(t, flag_column="converged")
    flagged = re.findall(r'<tr class="flag"><td>(\w+)</td>', html)
    assert flagged == ["green"]
    assert "R-hat alpha=1.05 &lt; 1.01" in html


def _index_tables(converged_green=False):
    keys = {"material": ["a", "a", "a", "b", "b", "b"], "channel": list(CHANNELS) * 2}
    sgd = pd.DataFrame({**keys, "converged": [True, converged_green, True, True, True, True],
                        "posterior_reason": ["converged", "too short", "converged",
                                             "converged", "converged", "converged"]})
    comp = pd.DataFrame({**keys, "sgd_cbrt_rms": [0.01] * 6, "ggx_cbrt_rms": [0.02] * 6,
                         "best_cbrt_rms": ["sgd"] * 6, "best_bic": ["ggx"] * 6})
    return sgd, comp


def test_index_page_links_and_flags(tmp_path):
    sgd, comp = _index_tables()
    rows = index_rows(sgd, comp, ["sgd", "ggx"])
    assert list(rows["material"]) == ["a", "b"]  # one row per material, order of sgd_params
    assert list(rows["converged"]) == [False, True]
    assert list(rows["note"]) == ["green: too short", ""]
    assert list(rows["sgd cbrt_rms"]) == [0.01, 0.01]
    assert list(rows["best BIC"]) == ["ggx", "ggx"]
    reports = {"a": tmp_path / "reports" / "a.html", "b": tmp_path / "reports" / "b.html"}
    html = index_page(sgd, comp, reports, ["sgd", "ggx"], base=tmp_path)
    assert '<a href="reports/a.html">a</a>' in html and '<a href="reports/b.html">b</a>' in html
    assert len(re.findall(r'<tr class="flag"><td><a href="reports/a.html">', html)) == 1
    assert len(re.findall(r'<tr class="flag">', html)) == 1
    assert "1 posterior channel not converged" in html
    assert "ΔE" not in html.split("<table>")[1]  # no render columns
    assert "<img src=\"data:image/png;base64," in html  # the error figure
    assert 'loading="lazy"' not in html  # no thumbnails given
    with pytest.raises(ValueError, match="disagree on rows: b/blue"):
        index_rows(sgd, comp.iloc[:5], ["sgd", "ggx"])


# ---------------------------------------------------------- slow: the whole report


def _sgd_fit(material):
    channels = {}
    for channel in CHANNELS:
        like = Likelihood(material.channel(channel, grazing_cut_deg=80.0), "sgd")
        nat = dict(published_params(NAME, channel))
        nat["sigma"] = like.gaussian_sigma(nat)
        channels[channel] = FitResult(
            material=NAME, channel=channel, model="sgd", kind="gaussian_cbrt",
            names=list(like.space.names), params=nat, objective=float(like.objective(nat)),
            loglike=float(like.loglike(nat)), status="Solve_Succeeded", success=True,
            iterations=0, inf_du=0.0, kkt_residual=0.0, wall_time=0.0, n_samples=like.n,
            total_weight=like.total_weight, n_subsample=like.n, starts={}, active=[],
            hessian_pd=True).to_dict()
    return {"material": NAME, "model": "sgd", "kind": "gaussian_cbrt", "channels": channels}


def _posterior(material, fit, channel, folder, rng):
    """summary.csv, diagnostics.json and idata.nc of perturbed draws around the fit."""
    entry = fit["channels"][channel]
    names = entry["names"]
    nsteps, nwalkers = 100, 8
    chain = np.empty((nsteps, nwalkers, len(names)))
    for i, n in enumerate(names):
        v = entry["params"][n]
        chain[:, :, i] = v + 0.01 * (abs(v) + 1e-3) * rng.standard_normal((nsteps, nwalkers))
    chain[:, :, names.index("alpha")] = np.abs(chain[:, :, names.index("alpha")])
    crit = ConvergenceCriteria(min_tau_multiple=1e6 if channel == NOT_CONVERGED else 1.0,
                               ess_min=10.0)
    diag = diagnose(chain, np.full(nwalkers, 0.4), names, crit)
    draws = add_derived({n: chain[:, :, i].T for i, n in enumerate(names)}, "sgd")
    cd = material.channel(channel, grazing_cut_deg=80.0)
    like = Likelihood(cd, "sgd")
    fitted = like.space.project({n: np.array([entry["params"][n]]) for n in like.space.names})
    coords = Coordinates(like.space, like.space.to_box(fitted).reshape(-1),
                         like.space.active(fitted))
    scale = honest_scale("sandwich", like, coords, np.column_stack([cd.i, cd.j, cd.k]),
                         tuple(cd.dims))
    report = {"model": "sgd", "kind": "gaussian_cbrt", "converged": bool(diag.converged),
              "reason": diag.reason, "diagnostics": diag.as_dict(), "scale": scale.as_dict(),
              "n_sub": len(cd)}
    folder.mkdir(parents=True)
    posterior_table(draws).to_csv(folder / "summary.csv", index_label="parameter")
    (folder / "diagnostics.json").write_text(json.dumps(report))
    to_inference_data(draws).to_netcdf(folder / "idata.nc")
    return draws


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    root = tmp_path_factory.mktemp("results")
    material = synthesize("sgd", NAME, dims=(8, 8, 16), seed=4, name=NAME,
                          noise=NoiseModel(kind="lognormal", sigma=0.05))
    data = root / f"{NAME}.binary"
    write_merl(data, material.values)
    material = Material.from_file(data)
    fits = {"sgd": _sgd_fit(material)}
    for model in ("beckmann", "ggx"):
        fits[model] = fit_material(material, model, data=DATA, subsample=0)
    paths = {k: [] for k in ("fits", "idata", "summaries", "diagnostics", "g1")}
    for model, fit in fits.items():
        path = root / "fits" / model / f"{NAME}.json"
        path.parent.mkdir(parents=True)
        path.write_text(json.dumps(fit))
        paths["fits"].append(path)
    rng = np.random.default_rng(0)
    for channel in CHANNELS:
        folder = root / "posterior" / NAME / channel
        draws = _posterior(material, fits["sgd"], channel, folder, rng)
        paths["idata"].append(folder / "idata.nc")
        paths["summaries"].append(folder / "summary.csv")
        paths["diagnostics"].append(folder / "diagnostics.json")
        ml = fits["sgd"]["channels"][channel]["params"]
        g1 = g1_posterior_refit(draws["alpha"].ravel()[:3], draws["p"].ravel()[:3],
                                alpha_ml=ml["alpha"], p_ml=ml["p"], material=NAME,
                                channel=channel, theta=theta_grid(65, 64),
                                band_theta=g1_band_theta(31, 30))
        path = root / "g1" / NAME / f"{channel}.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(g1))
        paths["g1"].append(path)
    metrics = root / "metrics" / f"{NAME}.json"
    metrics.parent.mkdir()
    metrics.write_text(json.dumps(evaluate_material(material, fits, data=DATA)))
    images = root / "renders" / NAME / "images"
    images.mkdir(parents=True)
    img = np.linspace(0, 1, 16 * 16 * 3).reshape(16, 16, 3)
    for label in ("data", "sgd", "ggx"):
        save_image(img, images / f"{label}.png")
    for label in ("sgd", "ggx"):
        save_heatmap(img[..., 0] * 3, images / f"{label}_delta_e.png", vmax=3.0)
    stats = images.parent / "delta_e.csv"
    pd.DataFrame({"material": NAME, "model": ["sgd", "beckmann", "ggx"],
                  "mean_delta_e": [0.5, 2.0, 1.0], "p95_delta_e": [1.0, 4.0, 2.0],
                  "n_pixels": 200}).to_csv(stats, index=False)
    inputs = load_material_inputs(data, fits=paths["fits"], idata=paths["idata"],
                                  summaries=paths["summaries"],
                                  diagnostics=paths["diagnostics"], g1=paths["g1"],
                                  metrics=metrics, renders=[stats], render_images=images)
    html = material_report(inputs, data_config=DATA, source="synthetic", n_draws=40,
                           corner_samples=300, seed=1)
    report = root / "reports" / f"{NAME}.html"
    report.parent.mkdir()
    report.write_text(html)
    return {"root": root, "html": html, "paths": paths, "metrics": metrics, "stats": stats,
            "report": report}


@pytest.mark.slow
def test_report_has_every_section(results):
    html = results["html"]
    for heading in ("Parameters and diagnostics", "Honest scale and exactness",
                    "Model comparison",
                    "Incidence-plane lobes", "Fresnel", "Shadowing G1", "Residual maps",
                    "Corner plots", "Renders"):
        assert f">{heading}</h2>" in html
        assert f'href="#{heading.lower().replace(" ", "-")}"' in html


@pytest.mark.slow
def test_report_is_self_contained_with_decodable_images(results):
    html = results["html"]
    images = re.findall(r'src="data:image/png;base64,([^"]+)"', html)
    # autocorrelation, lobes, Fresnel, G1, residual maps, 3 corner plots, 3 renders,
    # 2 Delta E maps
    assert len(images) == 5 + 3 + 3 + 2
    for data in images:
        assert base64.b64decode(data)[:8] == b"\x89PNG\r\n\x1a\n"
    assert not re.search(r'(src|href)="(?!data:|#)', html)  # nothing loaded from outside


@pytest.mark.slow
def test_report_figures_fit_inside_their_canvas(results):
    """Figures are saved without a tight bounding box, so each lays itself out inside its
    canvas: the outermost pixel frame of every plotted figure is background (clipped text
    or axes would cross it). The 16-pixel render images of the fixture are skipped."""
    import io

    from PIL import Image

    plotted = 0
    for data in re.findall(r'src="data:image/png;base64,([^"]+)"', results["html"]):
        im = np.asarray(Image.open(io.BytesIO(base64.b64decode(data))).convert("RGB"))
        if min(im.shape[:2]) <= 16:
            continue
        frame = np.concatenate([im[0], im[-1], im[:, 0], im[:, -1]])
        assert frame.min() >= 250, f"figure {plotted} ({im.shape[1]}x{im.shape[0]}) is clipped"
        plotted += 1
    assert plotted == 5 + 3 + 2  # autocorrelation, lobes, Fresnel, G1, residuals, corners, dE


@pytest.mark.slow
def test_non_converged_channel_is_flagged_with_its_reason(results):
    html = results["html"]
    diag = json.loads(next(p for p in results["paths"]["diagnostics"]
                           if p.parts[-2] == NOT_CONVERGED).read_text())
    assert not diag["converged"]
    assert f"Posterior of channel {NOT_CONVERGED} NOT CONVERGED" in html
    assert '<div class="note flag">' in html
    reason = diag["reason"].replace("<", "&lt;").replace(">", "&gt;")
    assert reason in html
    assert f"<h3>{NOT_CONVERGED} (NOT CONVERGED" in html
    for channel in CHANNELS:
        if channel != NOT_CONVERGED:
            assert f"<h3>{channel} (converged)</h3>" in html
    # the sampler diagnostics table: exactly the non-converged row is red
    diag_table = html.split("<h3>Sampler diagnostics</h3>")[1].split("</table>")[0]
    flagged = re.findall(r'<tr class="flag"><td>(\w+)</td>', diag_table)
    assert flagged == [NOT_CONVERGED]


@pytest.mark.slow
def test_report_numbers_come_from_the_files(results):
    html = results["html"]
    summary = pd.read_csv(next(p for p in results["paths"]["summaries"]
                               if p.parts[-2] == "red"), index_col="parameter")
    assert f"<td>{summary.loc['alpha', 'eti95_low']:.4g}</td>" in html
    diag = json.loads(next(p for p in results["paths"]["diagnostics"]
                           if p.parts[-2] == "blue").read_text())
    assert f"<td>{diag['scale']['n_eff']:.4g}</td>" in html
    assert f"<td>{diag['scale']['misfit']['lengths'][1]:.4g}</td>" in html
    d = diag["diagnostics"]
    assert f"Thresholds: R-hat &lt; {d['rhat_max']:.4g}, bulk and tail ESS &gt; " \
           f"{d['ess_min']:g}." in html
    metrics = json.loads(results["metrics"].read_text())
    ggx = metrics["channels"]["green"]["models"]["ggx"]["cbrt_rms"]
    assert f"<td>{ggx:.4g}</td>" in html
    assert "published sgd" in html


@pytest.mark.slow
def test_tables_and_index_from_the_same_files(results, tmp_path):
    p = results["paths"]
    inputs = load_inputs(fits=p["fits"], metrics=[results["metrics"]],
                         summaries=p["summaries"], diagnostics=p["diagnostics"], g1=p["g1"],
                         renders=[results["stats"]])
    tables = build_tables(inputs, [NAME], ["sgd", "beckmann", "ggx"])
    sgd = tables["sgd_params"].set_index("channel")
    assert not sgd.loc[NOT_CONVERGED, "converged"] and sgd["converged"].sum() == 2
    fit = json.loads(p["fits"][0].read_text())
    for channel in CHANNELS:
        # error of a Gaussian cube-root fit = sqrt(2 * objective)
        assert sgd.loc[channel, "error"] == pytest.approx(
            math.sqrt(2 * fit["channels"][channel]["objective"]), rel=1e-9)
    comparison = tables["model_comparison"]
    assert (comparison["best_mean_delta_e"] == "sgd").all()
    index = index_page(tables["sgd_params"], comparison, {NAME: results["report"]},
                       ["sgd", "beckmann", "ggx"], base=results["root"])
    assert f'<a href="reports/{NAME}.html">{NAME}</a>' in index
    assert "1 posterior channel not converged" in index
    assert len(re.findall(r'<tr class="flag">', index)) == 1
    assert "sgd mean ΔE" in index
    with pytest.raises(ValueError, match="no report for materials"):
        index_page(tables["sgd_params"], comparison, {}, ["sgd"], base=results["root"])


def test_corner_plot_of_a_pinned_parameter():
    # light-brown-fabric green (100-material benchmark): alpha pinned at its bound in every
    # draw; corner raises "no dynamic range" unless given a span
    import matplotlib.pyplot as plt

    from sgdstat.report.figures import corner_plot

    rng = np.random.default_rng(0)
    draws = np.column_stack([rng.normal(0.3, 0.01, 400), np.full(400, 2.0)])
    fig = corner_plot(draws, ["rho_d", "alpha"])
    lo, hi = fig.axes[3].get_xlim()  # the alpha histogram
    assert lo < 2.0 < hi and hi - lo < 1e-5
    assert fig.axes[0].get_xlim() == pytest.approx((draws[:, 0].min(), draws[:, 0].max()))
    plt.close(fig)
