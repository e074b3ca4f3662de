"""Binomial intervals against known values; logistic fits."""

from __future__ import annotations

import numpy as np
import pytest

from ctaf.capability.stats import (clopper_pearson_interval, fit_logistic, jeffreys_interval,
                                   wilson_interval)


def test_wilson_known_values():
    lo, hi = wilson_interval(18, 20)
    assert lo == pytest.approx(0.699, abs=2e-3) and hi == pytest.approx(0.972, abs=2e-3)
    lo, hi = wilson_interval(0, 100)
    assert lo == 0.0 and hi < 0.037
    # Textbook: 5/10 -> (0.237, 0.763).
    assert wilson_interval(5, 10) == pytest.approx((0.2366, 0.7634), abs=1e-3)


def test_jeffreys_known_values():
    # Brown, Cai & DasGupta (2001): 18/20 -> about (0.716, 0.979).
    lo, hi = jeffreys_interval(18, 20)
    assert lo == pytest.approx(0.716, abs=2e-3) and hi == pytest.approx(0.979, abs=2e-3)
    assert jeffreys_interval(0, 40)[0] == 0.0 and jeffreys_interval(40, 40)[1] == 1.0
    assert jeffreys_interval(0, 100)[1] < 0.037


def test_clopper_pearson_known_values():
    lo, hi = clopper_pearson_interval(0, 100)
    assert lo == 0.0 and hi == pytest.approx(0.0362, abs=5e-4)  # rule of three ~ 3/100
    lo, hi = clopper_pearson_interval(18, 20)
    assert lo == pytest.approx(0.683, abs=2e-3) and hi == pytest.approx(0.988, abs=2e-3)


@pytest.mark.parametrize("k,n", [(0, 5), (3, 7), (40, 40), (13, 40)])
def test_interval_symmetry_and_order(k, n):
    for f in (wilson_interval, jeffreys_interval, clopper_pearson_interval):
        lo, hi = f(k, n)
        assert 0.0 <= lo <= k / n <= hi <= 1.0
        lo2, hi2 = f(n - k, n)
        assert lo == pytest.approx(1 - hi2, abs=1e-9) and hi == pytest.approx(1 - lo2, abs=1e-9)


def test_interval_rejects_bad_counts():
    with pytest.raises(ValueError):
        wilson_interval(5, 3)


def test_logistic_recovers_known_curve():
    rng = np.random.default_rng(4)
    a, b = 6.0, -40.0  # x50 = 0.15
    xs = np.linspace(0.05, 0.25, 9)
    n = np.full(xs.size, 4000)
    k = rng.binomial(n, 1 / (1 + np.exp(-(a + b * xs))))
    fit = fit_logistic("rise_m", xs, k, n)
    assert fit.slope == pytest.approx(b, rel=0.1)
    assert fit.x50() == pytest.approx(0.15, abs=0.005)
    assert fit(0.05) > 0.9 and fit(0.25) < 0.1


def test_logistic_separation_is_finite_and_clamped():
    fit = fit_logistic("rise_m", [0.05, 0.10, 0.15, 0.20], [40, 40, 0, 0], [40] * 4)
    assert np.isfinite(fit.slope) and fit.slope < 0
    assert 0.10 < fit.x50() < 0.15
    assert 0.0 < fit(0.2) < 0.05 and 0.95 < fit(0.05) < 1.0
    assert fit(10.0) == fit(0.2) and fit(-1.0) == fit(0.05)  # clamped to the range
    flat = fit_logistic("width_m", [0.3, 0.6, 1.5], [0, 0, 0], [40] * 3)
    assert flat(1.0) < 0.01 and flat.slope == pytest.approx(0.0, abs=1e-6)
