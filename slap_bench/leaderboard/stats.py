"""Leaderboard statistics in plain numpy.

Conventions (``leaderboards/README.md`` repeats them):

- The unit of replication is the training seed (run). Scores form a ``(runs, tasks)`` matrix, one cell per
  (run, task seed), averaged over ``episodes_per_task``.
- **IQM**: the mean of the middle 50 % of the matrix's cells, trimming ``floor(0.25 n)`` values from each end
  (scipy's ``trim_mean(x, 0.25)``, the rliable convention).
- **95 % CI of the IQM**: percentile stratified bootstrap, strata = tasks: each resample draws, for every task
  independently, ``runs`` cells with replacement from that task's column; 10 000 resamples from
  ``np.random.default_rng(0)`` so the intervals are reproducible.
- **mean ± std**: mean over runs of each run's mean, and their standard deviation (ddof=1; None for one run),
  for comparison with the paper.
- **Success**: pooled over all episodes, with the Wilson score 95 % interval.
- **Relative path length** vs Pure Planning: ``1 - L_method / L_pure_planning`` per (run, task), paired by
  task seed with the reference's mean length on that task; pairs where either side failed are excluded
  (and counted). Positive = shorter plans than Pure Planning.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from slap_bench.leaderboard.registry import MIN_SEEDS_TO_RANK
from slap_bench.leaderboard.schema import Submission

Z95 = 1.959963984540054  # Phi^-1(0.975)
N_BOOTSTRAP = 10_000
BOOTSTRAP_SEED = 0


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion."""
    if n <= 0:
        raise ValueError("the Wilson interval needs at least one trial")
    if not 0 <= successes <= n:
        raise ValueError(f"successes={successes} must be in [0, n={n}]")
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def iqm(values: Sequence[float] | np.ndarray) -> float:
    """Interquartile mean of the finite values (NaN = missing); NaN if there are none."""
    x = np.asarray(values, dtype=np.float64).ravel()
    x = np.sort(x[~np.isnan(x)])
    if x.size == 0:
        return math.nan
    cut = int(0.25 * x.size)
    return float(x[cut : x.size - cut].mean())


def _iqm_rows(samples: np.ndarray) -> np.ndarray:
    """IQM of each row of ``samples`` (NaN = missing), vectorized."""
    x = np.sort(samples, axis=1)  # NaN sorts last
    n = (~np.isnan(x)).sum(axis=1)
    cut = (0.25 * n).astype(np.int64)
    lo, hi = cut, n - cut
    csum = np.concatenate([np.zeros((x.shape[0], 1)), np.cumsum(np.nan_to_num(x, nan=0.0), axis=1)], axis=1)
    rows = np.arange(x.shape[0])
    with np.errstate(invalid="ignore", divide="ignore"):
        return (csum[rows, hi] - csum[rows, lo]) / (hi - lo)


def stratified_bootstrap_ci(
    matrix: np.ndarray, reps: int = N_BOOTSTRAP, seed: int = BOOTSTRAP_SEED, level: float = 0.95
) -> tuple[float, float]:
    """Percentile CI of the IQM of a ``(runs, tasks)`` matrix, resampling runs within each task."""
    m = np.asarray(matrix, dtype=np.float64)
    if m.ndim != 2 or m.size == 0:
        raise ValueError(f"expected a non-empty (runs, tasks) matrix, got shape {m.shape}")
    if np.isnan(m).all():
        return math.nan, math.nan
    runs, tasks = m.shape
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, runs, size=(reps, runs, tasks))
    samples = m[idx, np.arange(tasks)[None, None, :]].reshape(reps, runs * tasks)
    stats = _iqm_rows(samples)
    stats = stats[~np.isnan(stats)]
    alpha = (1 - level) / 2
    return float(np.quantile(stats, alpha)), float(np.quantile(stats, 1 - alpha))


def mean_std(per_run: Sequence[float]) -> tuple[float, float | None]:
    x = np.asarray([v for v in per_run if not math.isnan(v)], dtype=np.float64)
    if x.size == 0:
        return math.nan, None
    return float(x.mean()), (float(x.std(ddof=1)) if x.size > 1 else None)


@dataclass(frozen=True)
class Aggregate:
    iqm: float
    ci95: tuple[float, float]
    mean: float
    std: float | None
    n_cells: int

    def as_dict(self) -> dict[str, Any]:
        return {
            "iqm": self.iqm,
            "ci95": list(self.ci95),
            "mean": self.mean,
            "std": self.std,
            "n": self.n_cells,
        }


def aggregate(matrix: np.ndarray) -> Aggregate:
    """IQM + stratified-bootstrap CI over the matrix, mean ± std over per-run means."""
    m = np.asarray(matrix, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        per_run = [float(np.nanmean(row)) if not np.isnan(row).all() else math.nan for row in m]
    mean, std = mean_std(per_run)
    return Aggregate(iqm(m), stratified_bootstrap_ci(m), mean, std, int((~np.isnan(m)).sum()))


def score_matrix(sub: Submission, value: str) -> np.ndarray:
    """``(runs, tasks)`` matrix of an episode field, averaged over a task's episodes, tasks in protocol order.
    ``value`` is an episode attribute, or ``"plan_length_success"``: the plan length, NaN where an episode of
    the cell failed. Cells without episodes are NaN."""
    seeds = list(sub.protocol.task_seeds)
    col = {t: k for k, t in enumerate(seeds)}
    out = np.full((len(sub.runs), len(seeds)), np.nan)
    for i, run in enumerate(sub.runs):
        cells: dict[int, list[float]] = {}
        for e in run.episodes:
            if value == "plan_length_success":
                v = float(e.plan_length) if e.success else math.nan
            else:
                v = float(getattr(e, value))
            cells.setdefault(e.task_seed, []).append(v)
        for t, vs in cells.items():
            if t in col:
                out[i, col[t]] = float(np.mean(vs))
    return out


def reference_lengths(reference: Submission) -> dict[int, float]:
    """Per task seed: the reference's mean plan length over its runs, NaN if any of them failed."""
    ref = score_matrix(reference, "plan_length_success")
    return {t: float(ref[:, k].mean()) for k, t in enumerate(reference.protocol.task_seeds)}


def relative_path_length(sub: Submission, reference: Submission) -> tuple[np.ndarray, int]:
    """``1 - L / L_ref`` per (run, task), paired by task seed; NaN where either side failed (or the reference
    has no such task). Also the number of such excluded cells."""
    ref = reference_lengths(reference)
    ref_len = np.array([ref.get(t, math.nan) for t in sub.protocol.task_seeds])
    rel = 1.0 - score_matrix(sub, "plan_length_success") / ref_len[None, :]
    return rel, int(np.isnan(rel).sum())


def probability_of_improvement(sub: Submission, reference: Submission) -> float:
    """P(L_method < L_ref) over (run, task) cells paired by task seed (failures count max steps; ties 1/2)."""
    method = score_matrix(sub, "plan_length")
    ref = score_matrix(reference, "plan_length")
    ref_len = {t: float(ref[:, k].mean()) for k, t in enumerate(reference.protocol.task_seeds)}
    scores = []
    for k, t in enumerate(sub.protocol.task_seeds):
        if t not in ref_len:
            continue
        for v in method[:, k]:
            if not math.isnan(v):
                scores.append(1.0 if v < ref_len[t] else 0.5 if v == ref_len[t] else 0.0)
    return float(np.mean(scores)) if scores else math.nan


def summarize(sub: Submission, reference: Submission | None = None) -> dict[str, Any]:
    """Every leaderboard number of one submission, recomputed from its episodes."""
    episodes = [e for r in sub.runs for e in r.episodes]
    k, n = sum(e.success for e in episodes), len(episodes)
    trained = [r for r in sub.runs if r.train_seed is not None]
    n_seeds = len(trained)
    training_free = not trained
    success = aggregate(score_matrix(sub, "success"))
    plan_length = aggregate(score_matrix(sub, "plan_length"))
    success_only = [e.plan_length for e in episodes if e.success]
    times = np.asarray([e.planning_time_s for e in episodes])
    counts = [r.shortcut_counts for r in sub.runs if r.shortcut_counts is not None]
    out: dict[str, Any] = {
        "env": sub.benchmark.env,
        "eval_split": sub.protocol.eval_split,
        "method": sub.method.name,
        "preset": sub.method.preset,
        "runs": len(sub.runs),
        "seeds": n_seeds,
        "episodes": n,
        "ranked": training_free or n_seeds >= MIN_SEEDS_TO_RANK,
        "success_rate": {
            "pooled": k / n,
            "successes": k,
            "wilson95": list(wilson_interval(k, n)),
            **success.as_dict(),
        },
        "plan_length": plan_length.as_dict(),
        "plan_length_success_only_mean": float(np.mean(success_only)) if success_only else None,
        "planning_time_s": {"mean": float(times.mean()), "median": float(np.median(times))},
        "train_env_steps": {
            "mean": float(np.mean([r.train_env_steps for r in sub.runs])),
            "total": int(sum(r.train_env_steps for r in sub.runs)),
        },
        "shortcut_counts": (
            {
                key: float(np.mean([getattr(c, key) for c in counts]))
                for key in ("candidates", "pruned", "learned", "used")
            }
            if counts
            else None
        ),
        "relative_path_length_vs_reference": None,
        "prob_improvement_vs_reference": None,
    }
    if reference is not None:
        rel, excluded = relative_path_length(sub, reference)
        if (~np.isnan(rel)).any():
            out["relative_path_length_vs_reference"] = {**aggregate(rel).as_dict(), "excluded": excluded}
        else:
            out["relative_path_length_vs_reference"] = {"excluded": excluded}
        out["prob_improvement_vs_reference"] = probability_of_improvement(sub, reference)
    return out
