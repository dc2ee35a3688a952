"""The hit/miss POD fit against curves it must recover (MIL-HDBK-1823A style)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from bifmorph_nodes.tools.campaign.pod import fit_pod

#: A known logistic POD: 50 % at level 0.1, 90 % at 0.1 + ln(9)/60 = 0.1366.
TRUE_INTERCEPT, TRUE_SLOPE = -6.0, 60.0
TRUE_A90 = (math.log(9.0) - TRUE_INTERCEPT) / TRUE_SLOPE


def _draw(rng, n, link="logit"):
    levels = rng.uniform(0.0, 0.3, n)
    eta = TRUE_INTERCEPT + TRUE_SLOPE * levels
    pod = stats.norm.cdf(eta / 1.7) if link == "probit" else 1 / (1 + np.exp(-eta))
    return levels, rng.random(n) < pod


def test_logit_fit_recovers_a90_within_its_confidence_bound():
    levels, hits = _draw(np.random.default_rng(7), 2000)
    fit = fit_pod(levels, hits)
    assert fit.status == "ok"
    # a90 within 3 of its delta-method standard errors ((a90/95 - a90) / 1.645)
    se = (fit.a90_95 - fit.a90) / stats.norm.ppf(0.95)
    assert abs(fit.a90 - TRUE_A90) < 3 * se
    assert fit.a90 < fit.a90_95
    assert fit.intercept == pytest.approx(TRUE_INTERCEPT, rel=0.2)
    assert fit.slope == pytest.approx(TRUE_SLOPE, rel=0.2)
    # the fitted curve and its bound cross 0.9 where they say
    assert fit.pod(fit.a90) == pytest.approx(0.9, abs=1e-9)
    assert fit.pod_lower(fit.a90_95) == pytest.approx(0.9, abs=1e-9)


def test_a90_95_bounds_the_true_a90_in_about_95_percent_of_campaigns():
    rng = np.random.default_rng(11)
    repeats = 300
    covered = sum(fit_pod(*_draw(rng, 300)).a90_95 >= TRUE_A90 for _ in range(repeats))
    # binomial(300, 0.95): sd 3.8 hits; the Wald bound is approximate, allow 4 sd
    assert abs(covered - 0.95 * repeats) <= 4 * math.sqrt(repeats * 0.95 * 0.05)


def test_probit_fit_on_probit_data_recovers_its_a90():
    # probit POD Phi((b0 + b1 a) / 1.7): 90 % at a = (1.7 z_0.9 + 6) / 60
    true_a90 = (1.7 * stats.norm.ppf(0.9) - TRUE_INTERCEPT) / TRUE_SLOPE
    fit = fit_pod(*_draw(np.random.default_rng(3), 2000, "probit"), link="probit")
    se = (fit.a90_95 - fit.a90) / stats.norm.ppf(0.95)
    assert abs(fit.a90 - true_a90) < 3 * se


def test_log_scale_fit_on_log_logistic_data():
    rng = np.random.default_rng(5)
    levels = rng.uniform(0.005, 0.3, 2000)
    # POD = 1 / (1 + exp(-(4 + 2 ln a))): 90 % at a = exp((ln 9 - 4) / 2)
    hits = rng.random(levels.size) < 1 / (1 + np.exp(-(4 + 2 * np.log(levels))))
    fit = fit_pod(levels, hits, scale="log")
    se = (fit.a90_95 - fit.a90) / stats.norm.ppf(0.95)
    assert abs(fit.a90 - math.exp((math.log(9) - 4) / 2)) < 3 * se


def test_separated_and_degenerate_data_are_reported_not_fitted():
    separated = fit_pod([0.01, 0.02, 0.1, 0.2], [False, False, True, True])
    assert separated.status == "separated" and math.isnan(separated.a90)
    assert "0.1" in separated.message and "0.02" in separated.message
    assert fit_pod([0.1, 0.2], [True, True]).status == "degenerate"
