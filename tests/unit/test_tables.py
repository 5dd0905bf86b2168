"""Tables of results/tables/ rebuilt from small workflow files written in a tmp dir.

The files have the workflow's layouts (fit JSON, summary.csv, diagnostics.json, G1 JSON,
metrics JSON, delta_e.csv) with hand-chosen numbers, so every expected value below is
read back from those files or computed from the chosen numbers, not from the tables.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from sgdstat.data.reference import CHANNELS, SGD_PARAMS, published_params, published_sgd
from sgdstat.models.sgd import sgd_K
from sgdstat.posterior.summary import TABLE_COLUMNS
from sgdstat.tables import VS_PUBLISHED_COLUMNS, build_tables, load_inputs, write_table

PUBLISHED = "green-plastic"  # in the published table
PRIVATE = "my-sample"  # not in it
MODELS = ("sgd", "beckmann", "ggx")
PARAMS = {
    "sgd": {"rho_d": 0.08, "rho_s": 0.15, "alpha": 0.002, "p": 0.75, "F0": 0.04,
            "F1": -0.004, "sigma": 0.03},
    "beckmann": {"rho_d": 0.1, "rho_s": 0.14, "m": 0.007, "F0": 0.04, "F1": -0.003,
                 "sigma": 0.16},
    "ggx": {"rho_d": 0.09, "rho_s": 0.14, "alpha": 0.007, "F0": 0.039, "F1": -0.003,
            "sigma": 0.1},
}
# cbrt_rms per (model, channel index): sgd best in red and green, ggx best in blue.
CBRT = {"sgd": (0.02, 0.03, 0.09), "beckmann": (0.16, 0.15, 0.2), "ggx": (0.1, 0.08, 0.05)}


def _fit(material, model, channel_shift):
    channels = {}
    for c, channel in enumerate(CHANNELS):
        params = {k: v * (1 + 0.1 * c + channel_shift) if k != "F1" else v
                  for k, v in PARAMS[model].items()}
        names = list(params)
        channels[channel] = {
            "material": material, "channel": channel, "model": model,
            "kind": "gaussian_cbrt", "names": names, "params": params,
            "objective": 1e-3, "loglike": 1000.0 * (c + 1), "status": "Solve_Succeeded",
            "success": True, "n_samples": 500, "hessian_pd": True,
            "std_errors": {k: 0.01 * (i + 1) * (c + 1) for i, k in enumerate(names)},
        }
    channels["green"]["status"] = "Maximum_Iterations_Exceeded"
    channels["green"]["success"] = False
    channels["green"]["std_errors"]["F1"] = None
    return {"material": material, "model": model, "kind": "gaussian_cbrt",
            "channels": channels}


def _summary(fit_entry, shift):
    params = fit_entry["params"]
    quantities = {**params, "K": float(sgd_K(params["alpha"], params["p"]))}
    rows = {}
    for name, v in quantities.items():
        half = 0.1 * abs(v) + 1e-4
        med = v * (1 + shift)
        rows[name] = [med, med, half / 2, med - half / 2, med + half / 2, med - half,
                      med + half, med - half, med + half]
    df = pd.DataFrame.from_dict(rows, orient="index", columns=list(TABLE_COLUMNS))
    df.index.name = "parameter"
    return df


def _diagnostics(converged):
    names = list(PARAMS["sgd"])
    per = {n: 1.0 for n in names}
    return {
        "model": "sgd", "kind": "gaussian_cbrt", "converged": converged,
        "reason": "converged" if converged else "chain 600 steps < 50 tau_max",
        "diagnostics": {"names": names, "nsteps": 600, "nwalkers": 16, "tau": per,
                        "rhat": per, "ess_bulk": per, "ess_tail": per, "burn": 10,
                        "thin": 1, "acceptance_mean": 0.4},
        "scale": {"method": "power", "n": 500, "n_eff": 250.0, "temper": 0.5,
                  "corr_length": [1.0, 1.0, 1.0]},
        "n_sub": 500,
    }


def _metrics(material, published):
    channels = {}
    for c, channel in enumerate(CHANNELS):
        models = {}
        for model in MODELS:
            models[model] = {"cbrt_rms": CBRT[model][c], "cosine_l2": 0.5 - CBRT[model][c],
                             "log_rms": CBRT[model][c] / 2,
                             "loglike": {"sgd": 900.0, "beckmann": 100.0, "ggx": 500.0}[model],
                             "n_params": len(PARAMS[model]), "n_samples": 500,
                             "bic": {"sgd": -1700.0, "beckmann": -150.0, "ggx": -1000.0}[model],
                             "status": "Solve_Succeeded", "success": True}
        models["ggx"]["loglike"] = "inf" if channel == "blue" else 500.0
        pub = None
        if published:
            row = published_sgd().set_index(["material", "channel"]).loc[(material, channel)]
            pub = {"params": published_params(material, channel), "cbrt_rms": 0.04,
                   "cosine_l2": 0.3, "log_rms": 0.02, "loglike": 800.0, "n_params": 7,
                   "n_samples": 500, "bic": 0.0, "K": float(row["K"]),
                   "paper_error": float(row["error"])}
        channels[channel] = {"n_samples": 500, "models": models, "published": pub}
    return {"material": material, "kind": "gaussian_cbrt", "models": list(MODELS),
            "published": published, "channels": channels}


def _g1(material, channel, c):
    rng = np.random.default_rng(c)
    n = 9
    draws = {"alpha": list(0.002 * (1 + 0.05 * rng.standard_normal(n))),
             "p": list(0.7 + 0.01 * rng.standard_normal(n)),
             "lambda": list(0.01 * (1 + 0.1 * rng.standard_normal(n))),
             "log10_c": list(3.5 + 0.1 * rng.standard_normal(n)),
             "k": list(2.6 + 0.1 * rng.standard_normal(n)),
             "theta0": list(1.5 + 0.001 * rng.standard_normal(n)),
             "max_err": list(1e-3 * (1 + 0.1 * rng.random(n))),
             "rms_err": list(1e-4 * (1 + 0.1 * rng.random(n)))}
    draws["c"] = list(10.0 ** np.asarray(draws["log10_c"]))
    intervals = {}
    for q, v in draws.items():
        lo, med, hi = np.quantile(v, [0.025, 0.5, 0.975])
        intervals[q] = {"median": med, "lower": lo, "upper": hi}
    point = {"alpha": 0.002, "p": 0.7, "lambda": 0.011, "c": 4000.0, "log10_c": math.log10(4000),
             "k": 2.61, "theta0": 1.5007, "max_err": 9e-4, "rms_err": 1.1e-4, "n_starts": 63,
             "status": "converged"}
    return {"material": material, "channel": channel, "level": 0.95, "n_draws": n,
            "point": point, "draws": draws, "intervals": intervals}


@pytest.fixture()
def tree(tmp_path):
    """Workflow files of one published and one private material; green of the published
    material is not converged; published K and rho_d of red lie outside our intervals."""
    paths = {k: [] for k in ("fits", "metrics", "summaries", "diagnostics", "g1", "renders")}
    for i, material in enumerate((PUBLISHED, PRIVATE)):
        for model in MODELS:
            path = tmp_path / "fits" / model / f"{material}.json"
            path.parent.mkdir(parents=True, exist_ok=True)
            fit = _fit(material, model, 0.01 * i)
            if material == PUBLISHED and model == "sgd":
                # ML at the published values, so the published value lies in our
                # intervals unless the summary is shifted away from it.
                for channel in CHANNELS:
                    fit["channels"][channel]["params"].update(published_params(material, channel))
            path.write_text(json.dumps(fit))
            paths["fits"].append(path)
        sgd = json.loads((tmp_path / "fits" / "sgd" / f"{material}.json").read_text())
        for c, channel in enumerate(CHANNELS):
            folder = tmp_path / "posterior" / material / channel
            folder.mkdir(parents=True)
            shift = 0.5 if (material == PUBLISHED and channel == "red") else 0.0
            _summary(sgd["channels"][channel], shift).to_csv(folder / "summary.csv")
            converged = not (material == PUBLISHED and channel == "green")
            (folder / "diagnostics.json").write_text(json.dumps(_diagnostics(converged)))
            paths["summaries"].append(folder / "summary.csv")
            paths["diagnostics"].append(folder / "diagnostics.json")
            g1 = tmp_path / "g1" / material / f"{channel}.json"
            g1.parent.mkdir(parents=True, exist_ok=True)
            g1.write_text(json.dumps(_g1(material, channel, c)))
            paths["g1"].append(g1)
        metrics = tmp_path / "metrics" / f"{material}.json"
        metrics.parent.mkdir(exist_ok=True)
        metrics.write_text(json.dumps(_metrics(material, material == PUBLISHED)))
        paths["metrics"].append(metrics)
        stats = tmp_path / "renders" / material / "delta_e.csv"
        stats.parent.mkdir(parents=True)
        pd.DataFrame({"material": material, "model": [*MODELS, "sgd_posterior_mean"],
                      "mean_delta_e": [1.0 + i, 3.0, 0.5, 1.1],
                      "p95_delta_e": [2.0, 6.0, 1.5, 2.2], "n_pixels": 100}).to_csv(
            stats, index=False)
        paths["renders"].append(stats)
    return paths


def _tables(paths, renders=True):
    p = dict(paths)
    if not renders:
        p["renders"] = []
    return build_tables(load_inputs(**p), [PUBLISHED, PRIVATE], MODELS)


def test_sgd_params_recomputed_from_files(tree):
    t = _tables(tree)["sgd_params"]
    assert list(t.columns[:10]) == ["material", "channel", *SGD_PARAMS, "K", "error"]
    assert len(t) == 6
    for path in tree["summaries"]:
        material, channel = path.parts[-3], path.parts[-2]
        row = t[(t["material"] == material) & (t["channel"] == channel)].iloc[0]
        fit = json.loads(
            next(f for f in tree["fits"] if f.parts[-2] == "sgd" and f.stem == material)
            .read_text())["channels"][channel]
        for name in SGD_PARAMS:
            assert row[name] == fit["params"][name]
        assert row["K"] == pytest.approx(float(sgd_K(fit["params"]["alpha"],
                                                     fit["params"]["p"])), rel=1e-12)
        summary = pd.read_csv(path, index_col="parameter")
        for q in (*SGD_PARAMS, "K"):
            assert row[f"{q}_median"] == summary.loc[q, "median"]
            assert row[f"{q}_lo95"] == summary.loc[q, "eti95_low"]
            assert row[f"{q}_hi95"] == summary.loc[q, "eti95_high"]
        diag = json.loads((path.parent / "diagnostics.json").read_text())
        assert row["converged"] == diag["converged"]
        assert row["posterior_reason"] == diag["reason"]
        metrics = json.loads(next(m for m in tree["metrics"] if m.stem == material).read_text())
        assert row["error"] == metrics["channels"][channel]["models"]["sgd"]["cbrt_rms"]
        assert row["fit_status"] == fit["status"]


def test_non_converged_and_failed_fit_are_flagged(tree):
    t = _tables(tree)["sgd_params"].set_index(["material", "channel"])
    assert not t.loc[(PUBLISHED, "green"), "converged"]
    assert "50 tau_max" in t.loc[(PUBLISHED, "green"), "posterior_reason"]
    assert t.drop(index=(PUBLISHED, "green"))["converged"].all()
    assert t.loc[(PRIVATE, "green"), "fit_status"] == "Maximum_Iterations_Exceeded"
    assert not t.loc[(PRIVATE, "green"), "fit_success"]


def test_other_model_tables_hold_laplace_errors(tree):
    t = _tables(tree)["beckmann_params"]
    fit = json.loads(next(f for f in tree["fits"] if f.parts[-2] == "beckmann"
                          and f.stem == PRIVATE).read_text())
    row = t[(t["material"] == PRIVATE) & (t["channel"] == "blue")].iloc[0]
    for name in ("rho_d", "rho_s", "m", "F0", "F1", "sigma"):
        assert row[name] == fit["channels"]["blue"]["params"][name]
        assert row[f"{name}_se"] == fit["channels"]["blue"]["std_errors"][name]
    green = t[(t["material"] == PRIVATE) & (t["channel"] == "green")].iloc[0]
    assert math.isnan(green["F1_se"])  # null standard error in the file
    assert "m_median" not in t.columns


def test_g1_table_point_and_intervals(tree):
    t = _tables(tree)["g1_params"]
    for path in tree["g1"]:
        g = json.loads(path.read_text())
        row = t[(t["material"] == g["material"]) & (t["channel"] == g["channel"])].iloc[0]
        for q in ("lambda", "c", "k", "theta0", "max_err"):
            assert row[q] == g["point"][q]
            lo, med, hi = np.quantile(g["draws"][q], [0.025, 0.5, 0.975])
            assert (row[f"{q}_lo95"], row[f"{q}_median"], row[f"{q}_hi95"]) == pytest.approx(
                (lo, med, hi), rel=1e-12)
        assert row["n_draws"] == len(g["draws"]["alpha"])


def test_model_comparison_winners_and_renders(tree):
    t = _tables(tree)["model_comparison"].set_index(["material", "channel"])
    for c, channel in enumerate(CHANNELS):
        row = t.loc[(PRIVATE, channel)]
        for model in MODELS:
            assert row[f"{model}_cbrt_rms"] == CBRT[model][c]
        expected = min(MODELS, key=lambda m: CBRT[m][c])
        assert row["best_cbrt_rms"] == expected
        assert row["best_cosine_l2"] == max(MODELS, key=lambda m: CBRT[m][c])  # 0.5 - cbrt
        assert row["best_bic"] == "sgd"
    # an infinite log-likelihood (an exact fit) wins
    assert t.loc[(PRIVATE, "red"), "best_loglike"] == "sgd"
    assert t.loc[(PRIVATE, "blue"), "best_loglike"] == "ggx"
    assert t.loc[(PRIVATE, "blue"), "ggx_loglike"] == math.inf
    stats = pd.read_csv(next(p for p in tree["renders"] if p.parts[-2] == PUBLISHED))
    for label, mean in zip(stats["model"], stats["mean_delta_e"], strict=True):
        assert (t.loc[PUBLISHED][f"{label}_mean_delta_e"] == mean).all()
    assert (t.loc[PUBLISHED, "best_mean_delta_e"] == "ggx").all()


def test_model_comparison_without_renders_has_no_delta_e_columns(tree):
    t = _tables(tree, renders=False)["model_comparison"]
    assert not [c for c in t.columns if "delta_e" in c]


def test_vs_published(tree):
    t = _tables(tree)["vs_published"]
    assert set(t["material"]) == {PUBLISHED}
    assert len(t) == 3 * 7
    table = published_sgd().set_index(["material", "channel"])
    for channel in CHANNELS:
        summary = pd.read_csv(
            next(p for p in tree["summaries"] if p.parts[-3] == PUBLISHED
                 and p.parts[-2] == channel), index_col="parameter")
        rows = t[t["channel"] == channel].set_index("parameter")
        for name in (*SGD_PARAMS, "K"):
            pub = table.loc[(PUBLISHED, channel), name]
            assert rows.loc[name, "published"] == pub
            lo, hi = summary.loc[name, "eti95_low"], summary.loc[name, "eti95_high"]
            assert rows.loc[name, "in_eti95"] == bool(lo <= pub <= hi)
        assert (rows["paper_error"] == table.loc[(PUBLISHED, channel), "error"]).all()
        assert (rows["published_cbrt_rms"] == 0.04).all()
    # the red summary is shifted by +50%: the published values fall outside
    assert not t[t["channel"] == "red"]["in_eti95"].any()
    assert t[t["channel"] == "green"].set_index("parameter").loc["rho_d", "in_eti95"]


def test_vs_published_without_published_materials_keeps_its_columns(tree):
    inputs = load_inputs(**tree)
    t = build_tables(inputs, [PRIVATE], MODELS)["vs_published"]
    assert t.empty and list(t.columns) == list(VS_PUBLISHED_COLUMNS)


def test_write_table_csv_and_latex(tree, tmp_path):
    t = _tables(tree)["g1_params"]
    csv, tex = write_table(t, tmp_path / "out" / "g1_params.csv")
    assert tex.name == "g1_params.tex" and tex.parent == csv.parent
    back = pd.read_csv(csv)
    assert back.shape == t.shape
    np.testing.assert_allclose(back["lambda_median"], t["lambda_median"], rtol=1e-12)
    text = tex.read_text()
    assert text.startswith("\\begin{tabular}") and "lambda\\_median" in text
    assert text.count("\\\\\n") == len(t) + 1  # header and one line per row


def test_missing_file_is_named(tree):
    tree = dict(tree)
    tree["summaries"] = [p for p in tree["summaries"] if p.parts[-2] != "blue"]
    with pytest.raises(KeyError, match="posterior summary.*blue"):
        _tables(tree)
