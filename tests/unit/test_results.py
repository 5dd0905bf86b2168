"""The results layer: the JSON codec, the fit file and the ML-vs-posterior join."""

import math

import numpy as np
import pandas as pd
import pytest

from sgdstat.models.sgd import sgd_K
from sgdstat.results import FitFile, as_float, ml_vs_posterior, read_json, to_jsonable, write_json


def test_codec_round_trip(tmp_path):
    value = {"a": np.float64(1.5), "b": [np.inf, -np.inf], "c": np.int64(3), "d": np.bool_(True),
             "e": np.array([0.25, np.nan])}
    write_json(to_jsonable(value), tmp_path / "x.json")
    back = read_json(tmp_path / "x.json", "a", "b")
    assert back["b"] == ["inf", "-inf"] and back["c"] == 3 and back["d"] is True
    assert [as_float(v) for v in back["b"]] == [math.inf, -math.inf]
    assert math.isnan(as_float(back["e"][1])) and math.isnan(as_float(None))
    with pytest.raises(ValueError, match="no z"):
        read_json(tmp_path / "x.json", "z")


def test_fit_file_decodes_params():
    fit = FitFile.of({"material": "m", "model": "sgd", "kind": "gaussian_cbrt",
                      "channels": {"red": {"params": {"alpha": 0.1, "sigma": "inf"}}}})
    assert FitFile.of(fit) is fit and fit.channels == ["red"] and fit["model"] == "sgd"
    assert fit.params("red") == {"alpha": 0.1, "sigma": math.inf}
    assert fit.params("red", ["alpha"]) == {"alpha": 0.1}
    with pytest.raises(KeyError):
        fit.params("red", ["p"])


def test_ml_vs_posterior_joins_and_derives_K():
    summary = pd.DataFrame({"median": [0.1, 0.7, 150.0], "sd": [0.01, 0.1, 5.0],
                            "eti95_low": [0.08, 0.5, 140.0], "eti95_high": [0.12, 0.9, 160.0]},
                           index=pd.Index(["alpha", "p", "K"], name="parameter"))
    joined = ml_vs_posterior({"alpha": 0.11, "p": "0.6"}, summary)
    assert list(joined.columns) == ["ml", "median", "lo95", "hi95", "sd"]
    assert joined.loc["K", "ml"] == pytest.approx(float(sgd_K(0.11, 0.6)), rel=1e-12)
    assert joined.loc["p", "lo95"] == 0.5 and joined.loc["alpha", "hi95"] == 0.12
    with pytest.raises(KeyError, match="has no row 'rho_d'"):
        ml_vs_posterior({}, summary, ["rho_d"])
