"""The statistics of the verdicts: the paired t-test, Holm's step-down correction, the minimum detectable effect."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from mvvbench.report.inference import holm_adjusted, minimum_detectable_effect, paired_t_p_value, power


def test_paired_p_value_is_the_two_sided_one_sample_t_test_of_the_differences():
    differences = np.array([1.5, -0.2, 2.4, 0.9, 1.1])
    assert paired_t_p_value(differences) == pytest.approx(stats.ttest_1samp(differences, 0.0).pvalue)


def test_too_few_folds_or_identical_cells_give_no_p_value():
    assert math.isnan(paired_t_p_value(np.array([3.0])))
    assert math.isnan(paired_t_p_value(np.zeros(4)))
    assert paired_t_p_value(np.full(4, 2.0)) == 0.0, "a constant nonzero difference has an infinite t statistic"


def test_holm_adjusted_p_values_follow_the_step_down_rule():
    # Sorted 0.005, 0.01, 0.03, 0.04 -> x4, x3, x2, x1 = 0.02, 0.03, 0.06, 0.04 -> running maximum 0.02, 0.03, 0.06, 0.06.
    assert holm_adjusted([0.01, 0.04, 0.03, 0.005]) == pytest.approx([0.03, 0.06, 0.06, 0.02])
    assert holm_adjusted([0.01, math.nan]) == pytest.approx([0.02, 1.0]), "a comparison that could not be made counts as p = 1"


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(min_value=0.0, max_value=1.0), min_size=1, max_size=12))
def test_holm_lies_between_the_raw_p_values_and_bonferroni_and_keeps_their_order(p_values):
    adjusted = np.array(holm_adjusted(p_values))
    raw = np.array(p_values)
    assert (adjusted >= raw - 1e-12).all()
    assert (adjusted <= np.minimum(1.0, len(raw) * raw) + 1e-12).all()
    order = np.argsort(raw, kind="stable")
    assert (np.diff(adjusted[order]) >= -1e-12).all()


def test_mde_shrinks_with_more_folds():
    effects = [minimum_detectable_effect(2.0, n, 0.05 / 8) for n in (3, 5, 10, 20, 50)]
    assert all(a > b for a, b in zip(effects, effects[1:], strict=False))


def test_mde_scales_with_the_spread_and_grows_with_a_stricter_alpha():
    assert minimum_detectable_effect(3.0, 5, 0.05) == pytest.approx(3 * minimum_detectable_effect(1.0, 5, 0.05))
    assert minimum_detectable_effect(1.0, 5, 0.05 / 8) > minimum_detectable_effect(1.0, 5, 0.05)
    assert math.isnan(minimum_detectable_effect(1.0, 1, 0.05)) and minimum_detectable_effect(0.0, 5, 0.05) == 0.0


def test_mde_approaches_the_normal_approximation_for_many_folds():
    n, alpha = 400, 0.05
    normal = (stats.norm.ppf(1 - alpha / 2) + stats.norm.ppf(0.8)) / math.sqrt(n)
    assert minimum_detectable_effect(1.0, n, alpha) == pytest.approx(normal, rel=0.01)


def test_the_paired_t_test_detects_the_mde_with_80_percent_power():
    n, sd, alpha = 5, 2.0, 0.05 / 8
    effect = minimum_detectable_effect(sd, n, alpha)
    assert power(effect, sd, n, alpha) == pytest.approx(0.8)
    draws = np.random.default_rng(0).normal(effect, sd, (40_000, n))
    t = draws.mean(axis=1) / (draws.std(axis=1, ddof=1) / math.sqrt(n))
    detected = np.mean(t > stats.t.ppf(1 - alpha / 2, n - 1))
    assert detected == pytest.approx(0.8, abs=0.01)
