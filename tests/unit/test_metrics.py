"""Metrics against hand-computed values and their defining properties."""

import numpy as np
import pytest

from sgdstat import metrics


def test_metrics_zero_for_perfect_fit():
    rng = np.random.default_rng(0)
    data = rng.uniform(0.01, 5.0, 100)
    cos_i = rng.uniform(0.1, 1.0, 100)
    for value in metrics.all_metrics(data, data, cos_i).values():
        assert value == 0.0


def test_cbrt_rms_matches_direct_formula():
    data = np.array([8.0, 27.0, 1.0])
    model = np.array([1.0, 8.0, 1.0])
    # cube roots 2, 3, 1 against 1, 2, 1: residuals 1, 1, 0
    assert metrics.cbrt_rms(data, model) == pytest.approx(np.sqrt(2.0 / 3.0), rel=1e-15)


def test_weights_select_samples():
    data = np.array([8.0, 27.0])
    model = np.array([1.0, 27.0])
    assert metrics.cbrt_rms(data, model, weights=np.array([0.0, 1.0])) == 0.0
    assert metrics.cbrt_rms(data, model, weights=np.array([1.0, 0.0])) == pytest.approx(1.0)


def test_cosine_and_log_metrics_by_hand():
    data = np.array([2.0, 1.0])
    model = np.array([1.0, 1.0])
    cos_i = np.array([0.5, 1.0])
    assert metrics.cosine_l2(data, model, cos_i) == pytest.approx(np.sqrt(0.25 / 2))
    expected = np.sqrt((np.log(2.0) - np.log(1.5)) ** 2 / 2)
    assert metrics.log_rms(data, model, cos_i) == pytest.approx(expected, rel=1e-14)


def test_bic_and_errors():
    assert metrics.bic(-10.0, 3, np.e**2) == pytest.approx(26.0)
    with pytest.raises(ValueError, match="sample"):
        metrics.bic(0.0, 1, 0)
    with pytest.raises(ValueError, match="weights sum to zero"):
        metrics.cbrt_rms(np.ones(2), np.ones(2), weights=np.zeros(2))
