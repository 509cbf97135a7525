"""Leaderboard statistics against independently computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_leaderboard_validate import TEST_SEEDS, make_submission_dict

from slap_bench.leaderboard.schema import Submission
from slap_bench.leaderboard.stats import (
    iqm,
    mean_std,
    relative_path_length,
    stratified_bootstrap_ci,
    summarize,
    wilson_interval,
)


def test_iqm_by_hand() -> None:
    assert iqm([1, 2, 3, 4, 5, 6, 7, 8]) == pytest.approx(4.5)  # drop 1, 2 and 7, 8
    assert iqm([10, 1, 100, 3, 2]) == pytest.approx(5.0)  # sorted 1 2 3 10 100: drop one each end
    assert iqm([4, 1, 7, 100]) == pytest.approx(5.5)  # n=4: drop one each end
    assert iqm([3, 9, 6]) == pytest.approx(6.0)  # n=3: floor(0.75) = 0, nothing dropped
    assert iqm([[1, 2], [3, 4]]) == pytest.approx(2.5)  # a matrix is flattened
    assert iqm([7]) == 7.0
    assert iqm([1, math.nan, 2, 3, 4]) == pytest.approx(2.5)  # NaN is missing
    assert math.isnan(iqm([]))
    assert math.isnan(iqm([math.nan]))
    x = np.arange(1, 21, dtype=float)  # n=20: drop 5 each end -> mean of 6..15
    assert iqm(x) == pytest.approx(10.5)


def test_wilson_closed_form() -> None:
    # 8/10 at z=1.96: centre (p + z^2/2n)/(1 + z^2/n), half z*sqrt(p(1-p)/n + z^2/4n^2)/(1 + z^2/n)
    lo, hi = wilson_interval(8, 10)
    assert (lo, hi) == pytest.approx((0.4901625, 0.9433178), abs=1e-6)
    assert wilson_interval(0, 10) == pytest.approx((0.0, 0.2775328), abs=1e-6)
    assert wilson_interval(10, 10) == pytest.approx((0.7224672, 1.0), abs=1e-6)
    lo, hi = wilson_interval(50, 100)
    assert (lo + hi) / 2 == pytest.approx(0.5) and hi - lo == pytest.approx(2 * 0.0961685, abs=1e-6)
    with pytest.raises(ValueError):
        wilson_interval(0, 0)
    with pytest.raises(ValueError):
        wilson_interval(3, 2)


def test_mean_std_uses_ddof_1_and_none_for_one_run() -> None:
    assert mean_std([1.0, 2.0, 3.0]) == pytest.approx((2.0, 1.0))
    assert mean_std([5.0]) == (5.0, None)


def test_bootstrap_matches_a_naive_loop() -> None:
    """The vectorized stratified bootstrap equals resampling runs per task in a loop with the same draws."""
    rng = np.random.default_rng(1)
    m = rng.normal(30, 5, size=(4, 6))
    m[1, 2] = math.nan
    reps = 500
    draws = np.random.default_rng(0).integers(0, 4, size=(reps, 4, 6))
    naive = [iqm(np.stack([m[draws[r, :, t], t] for t in range(6)], axis=1)) for r in range(reps)]
    lo, hi = stratified_bootstrap_ci(m, reps=reps, seed=0)
    assert (lo, hi) == pytest.approx((np.quantile(naive, 0.025), np.quantile(naive, 0.975)))


def test_bootstrap_ci_is_reproducible_contains_the_iqm_and_shrinks() -> None:
    rng = np.random.default_rng(2)
    m = rng.normal(40, 6, size=(5, 10))
    first, second = stratified_bootstrap_ci(m), stratified_bootstrap_ci(m)
    assert first == second  # np.random.default_rng(0) every time
    assert first[0] < iqm(m) < first[1]
    wide = stratified_bootstrap_ci(rng.normal(40, 6, size=(3, 10)))
    narrow = stratified_bootstrap_ci(rng.normal(40, 6, size=(30, 10)))
    assert narrow[1] - narrow[0] < wide[1] - wide[0]


def test_bootstrap_ci_coverage() -> None:
    """On datasets drawn from a symmetric distribution with centre 50 (IQM = 50), the 95 % CI covers 50 in
    roughly 95 % of datasets."""
    rng = np.random.default_rng(3)
    trials, hits = 200, 0
    for _ in range(trials):
        m = 50 + rng.normal(0, 4, size=(10, 10))
        lo, hi = stratified_bootstrap_ci(m, reps=1000, seed=int(rng.integers(1 << 30)))
        hits += lo <= 50 <= hi
    assert 0.88 <= hits / trials <= 0.99


def test_bootstrap_edge_cases() -> None:
    assert stratified_bootstrap_ci(np.full((3, 4), 7.0)) == (7.0, 7.0)
    one_run = np.array([[30.0, 32.0, 35.0]])
    assert stratified_bootstrap_ci(one_run) == (iqm(one_run), iqm(one_run))  # nothing to resample
    nan = stratified_bootstrap_ci(np.full((2, 2), math.nan))
    assert all(math.isnan(v) for v in nan)
    with pytest.raises(ValueError):
        stratified_bootstrap_ci(np.zeros((0, 3)))


def _sub(method: str, seeds: tuple, length) -> Submission:
    return Submission.model_validate(make_submission_dict(method, seeds, length))


def test_relative_path_length_is_paired_by_task_and_excludes_failures() -> None:
    ref_len = {t: 40 + (t % 4) * 5 for t in TEST_SEEDS}
    ref = _sub("pure_planning", (None,), lambda r, t: ref_len[t])
    sub = _sub("slap", (0, 1, 2, 3, 4), lambda r, t: ref_len[t] // 2 + r)
    rel, excluded = relative_path_length(sub, ref)
    expected = np.array([[1 - (ref_len[t] // 2 + r) / ref_len[t] for t in TEST_SEEDS] for r in range(5)])
    assert excluded == 0
    assert rel == pytest.approx(expected)

    data = make_submission_dict("slap", (0, 1, 2, 3, 4), lambda r, t: ref_len[t] // 2 + r)
    failed = data["runs"][2]["episodes"][4]
    failed["success"], failed["plan_length"] = False, 100
    rel, excluded = relative_path_length(Submission.model_validate(data), ref)
    assert excluded == 1 and math.isnan(rel[2, 4]) and not np.isnan(np.delete(rel.ravel(), 2 * 10 + 4)).any()


def test_summary_numbers() -> None:
    ref = _sub("pure_planning", (None,), lambda r, t: 40)
    data = make_submission_dict("slap", (0, 1, 2, 3, 4), lambda r, t: 20 + 2 * r)
    data["runs"][0]["episodes"][0].update(success=False, plan_length=100)
    s = summarize(Submission.model_validate(data), ref)
    lengths = np.array([[20 + 2 * r] * 10 for r in range(5)], dtype=float)
    lengths[0, 0] = 100
    assert s["episodes"] == 50 and s["seeds"] == 5 and s["ranked"]
    assert s["success_rate"]["pooled"] == pytest.approx(49 / 50)
    assert s["success_rate"]["wilson95"] == pytest.approx(list(wilson_interval(49, 50)))
    assert s["plan_length"]["iqm"] == pytest.approx(iqm(lengths))
    assert s["plan_length"]["mean"] == pytest.approx(lengths.mean(axis=1).mean())
    assert s["plan_length"]["std"] == pytest.approx(lengths.mean(axis=1).std(ddof=1))
    assert s["plan_length_success_only_mean"] == pytest.approx(np.delete(lengths.ravel(), 0).mean())
    assert s["relative_path_length_vs_reference"]["excluded"] == 1
    rel = 1 - lengths / 40
    rel[0, 0] = math.nan  # a failed pair is excluded
    assert s["relative_path_length_vs_reference"]["iqm"] == pytest.approx(iqm(rel))
    assert s["relative_path_length_vs_reference"]["iqm"] == pytest.approx(
        9.95 / 25
    )  # by hand: 49 cells, cut 12
    assert s["prob_improvement_vs_reference"] == pytest.approx(49 / 50)
    assert s["train_env_steps"]["mean"] == 6100
    few = summarize(_sub("slap", (0, 1), lambda r, t: 30))
    assert not few["ranked"] and few["relative_path_length_vs_reference"] is None
    assert summarize(ref)["ranked"]  # a method without training is deterministic: one run suffices
