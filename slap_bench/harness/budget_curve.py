"""``python -m slap_bench.harness.budget_curve``: SLAP plan length against the RL steps spent on shortcuts.

Shortcuts are trained in value order, so the library SLAP would have had with a smaller RL budget is the
value-ordered prefix of a finished run's manifest that fits that budget. This evaluates each prefix on a
split and writes one CSV row per budget (and a PNG plot)::

    python -m slap_bench.harness.budget_curve --env obstacle_tower \\
        --library runs/obstacle_tower/slap/default/seed0/shortcuts --budgets 0 100000 300000 600000

Budget 0 keeps no shortcut (Pure Planning). Nothing is retrained.
"""

from __future__ import annotations

import argparse
import csv
import functools
import io
import statistics
import sys
from pathlib import Path

from slap_bench import slap
from slap_bench.harness.envs import ENVS
from slap_bench.harness.method import evaluate_planner
from slap_bench.harness.presets import PRESETS
from slap_bench.harness.splits import get_split
from slap_bench.io import atomic_write_bytes
from slap_bench.shortcuts.library import Manifest, trained_within

FIELDS = ("rl_env_steps", "budget", "shortcuts", "success_rate", "plan_length_mean", "plan_length_std",
          "planning_time_s_mean")


def curve(env: str, preset: str, library: Path, budgets: list[int], task_seeds: list[int], split: str,
          progress: bool = True, workers: int = 1) -> list[dict[str, float]]:
    """One row per budget: what SLAP reaches on ``task_seeds`` with the shortcuts trained within it."""
    spec = ENVS[env]
    config = PRESETS[env][preset].slap
    system_factory = spec.system_factory(**dict(get_split(env, split).env_kwargs))
    system = system_factory()
    manifest = Manifest(library)
    rows = []
    for budget in sorted(budgets):
        kept = trained_within(manifest, budget)
        spent = sum(int(manifest.entries[s].get("env_steps", 0)) for s in kept)
        planner = slap.make_planner(system, config, library, max_rl_steps=budget)
        factory = functools.partial(slap.make_planner, config=config, library_dir=library, max_rl_steps=budget)
        episodes = evaluate_planner(planner, system, task_seeds, f"budget {budget}", progress=progress,
                                    parallel=(factory, system_factory, workers))
        lengths = [e.plan_length for e in episodes]
        rows.append({
            "rl_env_steps": spent,
            "budget": budget,
            "shortcuts": len(kept),
            "success_rate": sum(e.success for e in episodes) / len(episodes),
            "plan_length_mean": statistics.fmean(lengths),
            "plan_length_std": statistics.pstdev(lengths),
            "planning_time_s_mean": statistics.fmean(e.planning_time_s for e in episodes),
        })
        print(", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in rows[-1].items()),
              flush=True)
    return rows


def _steps_label(value: float, _pos: object = None) -> str:
    """Axis label for a step count: 0, 50k, 1.5M."""
    if abs(value) >= 1e6:
        return f"{value / 1e6:g}M"
    return f"{value / 1e3:g}k" if abs(value) >= 1e3 else f"{value:g}"


def _plot(rows: list[dict[str, float]], title: str) -> bytes:
    import matplotlib
    import matplotlib.ticker

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.2))
    ax.errorbar([r["rl_env_steps"] for r in rows], [r["plan_length_mean"] for r in rows],
                yerr=[r["plan_length_std"] for r in rows], marker="o", capsize=3)
    ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(_steps_label))
    ax.set_xlabel("RL env steps spent on shortcuts")
    ax.set_ylabel("plan length (env steps)")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120)
    plt.close(fig)
    return buf.getvalue()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m slap_bench.harness.budget_curve", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", required=True, choices=sorted(ENVS))
    parser.add_argument("--preset", default="default", help="the preset the library was trained with")
    parser.add_argument("--library", type=Path, required=True, help="a SLAP run's shortcuts/ folder")
    parser.add_argument("--budgets", nargs="+", type=int, required=True, metavar="STEPS")
    parser.add_argument("--split", default="test")
    parser.add_argument("--task-seeds", nargs="+", type=int, default=None)
    parser.add_argument("--out", type=Path, default=None, help="CSV path (default: <library>/budget_curve.csv)")
    parser.add_argument("--workers", type=int, default=2, help="parallel evaluation processes")
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)

    def fail(message: str) -> int:
        print(f"{parser.prog}: error: {message}", file=sys.stderr)
        return 2

    if args.preset not in PRESETS[args.env]:
        return fail(f"unknown preset {args.preset!r} for {args.env}; valid presets: {sorted(PRESETS[args.env])}")
    if not (args.library / "manifest.json").exists():
        return fail(f"{args.library} has no manifest.json: pass the shortcuts/ folder of a SLAP run")
    if any(b < 0 for b in args.budgets):
        return fail(f"budgets must be >= 0, got {args.budgets}")
    try:
        split = get_split(args.env, args.split)
    except KeyError as exc:
        return fail(str(exc.args[0]))
    task_seeds = args.task_seeds or list(split.task_seeds)
    out = args.out or args.library / "budget_curve.csv"
    if out.exists():
        return fail(f"{out} exists; pass another --out")
    rows = curve(args.env, args.preset, args.library, args.budgets, task_seeds, args.split, not args.no_progress,
                 args.workers)
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=FIELDS)
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_bytes(out, text.getvalue().encode())
    atomic_write_bytes(out.with_suffix(".png"), _plot(rows, f"SLAP on {args.env} ({args.split}, {len(task_seeds)} tasks)"))
    print(f"wrote {out} and {out.with_suffix('.png')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
