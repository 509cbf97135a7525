"""``leaderboards/README.md`` and its plots, from the submissions under ``leaderboards/<env>/*.json``.

Every number is recomputed from the episodes; invalid files are listed with their first errors and not
ranked. The output has no timestamps, so rendering twice gives identical files.
"""

from __future__ import annotations

import io
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from slap_bench.io import atomic_write_bytes
from slap_bench.leaderboard.registry import (
    BENCHMARK_ENVS,
    METHOD_CARDS,
    MIN_SEEDS_TO_RANK,
    REFERENCE_METHOD,
    TRACKS,
    derive_track,
)
from slap_bench.leaderboard.schema import Submission
from slap_bench.leaderboard.stats import summarize
from slap_bench.leaderboard.validate import Report, validate_file

PLOT_DIR = "plots"
#: the split of the at-a-glance table (every env has one)
OVERVIEW_SPLIT = "test"


@dataclass
class Row:
    path: Path
    sub: Submission
    stats: dict[str, Any]
    track: str
    is_reference: bool
    certified: bool


def _pick_reference(sub: Submission, candidates: list[Submission]) -> Submission | None:
    refs = [c for c in candidates if c.method.name == REFERENCE_METHOD]
    same = [c for c in refs if c.method.preset == sub.method.preset]
    return (same or refs or [None])[0]


def collect(root: Path) -> tuple[dict[str, dict[str, list[Row]]], list[Report], list[str]]:
    """Valid rows per env and eval split, the reports of invalid files, and notes on skipped folders."""
    tables: dict[str, dict[str, list[Row]]] = {}
    rejected: list[Report] = []
    notes: list[str] = []
    if not root.is_dir():
        return tables, rejected, notes
    for env_dir in sorted(p for p in root.iterdir() if p.is_dir()):
        if env_dir.name == "schema" or env_dir.name == PLOT_DIR:
            continue
        if env_dir.name not in BENCHMARK_ENVS:
            notes.append(f"`{env_dir.name}/` is not a benchmark env; its files were not read")
            continue
        valid: list[tuple[Path, Submission]] = []
        for path in sorted(env_dir.glob("*.json")):
            report = validate_file(path)
            if not report.valid:
                rejected.append(report)
            elif report.submission.benchmark.env != env_dir.name:  # type: ignore[union-attr]
                report.error(
                    "benchmark.env",
                    "env-folder",
                    f"a {report.submission.benchmark.env} submission "  # type: ignore[union-attr]
                    f"in the {env_dir.name}/ folder",
                )
                rejected.append(report)
            else:
                valid.append((path, report.submission))  # type: ignore[arg-type]
        by_split: dict[str, list[tuple[Path, Submission]]] = {}
        for path, sub in valid:
            by_split.setdefault(sub.protocol.eval_split, []).append((path, sub))
        for split, items in sorted(by_split.items()):
            subs = [s for _, s in items]
            rows = []
            for path, sub in items:
                ref = _pick_reference(sub, subs)
                rows.append(
                    Row(
                        path,
                        sub,
                        summarize(sub, ref),
                        derive_track(sub.method.uses.model_dump()) or "-",
                        ref is sub,
                        sub.certificate is not None,
                    )
                )
            rows.sort(key=_row_key)
            tables.setdefault(env_dir.name, {})[split] = rows
    return tables, rejected, notes


def _row_key(row: Row) -> tuple[Any, ...]:
    track_order = [t.name for t in TRACKS]
    s = row.stats
    return (
        track_order.index(row.track) if row.track in track_order else len(track_order),
        not s["ranked"],
        -s["success_rate"]["pooled"],
        s["plan_length"]["iqm"],
        row.path.name,
    )


# ---- formatting -------------------------------------------------------------------------------------------
def _num(x: float | None, digits: int = 1) -> str:
    return "–" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}f}"


def _ci(ci: list[float], digits: int = 1, scale: float = 1.0) -> str:
    if any(math.isnan(v) for v in ci):
        return ""
    return f" [{ci[0] * scale:.{digits}f}, {ci[1] * scale:.{digits}f}]"


def _steps(n: float) -> str:
    if n >= 1e6:
        return f"{n / 1e6:.2f}M"
    if n >= 1e3:
        return f"{n / 1e3:.1f}k"
    return f"{n:.0f}"


def _relative(row: Row) -> str:
    if row.is_reference:
        return "reference"
    rel = row.stats["relative_path_length_vs_reference"]
    if rel is None:
        return "– (no reference)"
    if "iqm" not in rel:
        return f"– ({rel['excluded']} excluded)"
    value = rel["iqm"]
    arrow = "↓" if value > 0 else "↑" if value < 0 else "±"
    text = f"{arrow}{abs(value) * 100:.0f} %{_ci(rel['ci95'], 0, 100)}"
    return text + (f" ({rel['excluded']} excl.)" if rel["excluded"] else "")


def _cells(row: Row, readme_dir: Path) -> list[str]:
    s, m = row.stats, row.sub.method
    link = row.path.relative_to(readme_dir).as_posix()
    name = m.display_name or m.name
    succ = s["success_rate"]
    lo, hi = succ["wilson95"]
    pl = s["plan_length"]
    seeds = "–" if not s["seeds"] else str(s["seeds"])
    if not s["ranked"]:
        seeds += f" (unranked, < {MIN_SEEDS_TO_RANK})"
    commit = (m.code_commit or "–")[:7] + ("*" if m.code_dirty else "")
    return [
        f"[{name}]({link})",
        preset_label(m),
        row.track,
        seeds,
        f"{succ['pooled'] * 100:.0f} % [{lo * 100:.0f}, {hi * 100:.0f}]",
        f"{_num(pl['iqm'])}{_ci(pl['ci95'])}",
        _num(pl["mean"]) + (f" ± {pl['std']:.1f}" if pl["std"] is not None else ""),
        _relative(row),
        f"{s['planning_time_s']['mean']:.2f} s",
        _steps(s["train_env_steps"]["mean"]),
        "yes" if row.certified else "no",
        commit,
    ]


def preset_label(method: Any) -> str:
    """The preset's name, and the planner fields changed at evaluation (``run --planner``) if any."""
    overrides = method.config.get("planner_overrides") or {}
    if not isinstance(overrides, dict) or not overrides:
        return method.preset
    return f"{method.preset} + planner {', '.join(f'{k}={json.dumps(v)}' for k, v in sorted(overrides.items()))}"


HEADER = [
    "method",
    "preset",
    "track",
    "#seeds",
    "success [Wilson 95 % CI]",
    "plan length IQM [95 % CI]",
    "plan length mean ± std",
    "relative path length vs Pure Planning",
    "planning time / episode",
    "train env steps / seed",
    "certified",
    "commit",
]


def _overview_cell(row: Row, readme_dir: Path) -> str:
    s, m = row.stats, row.sub.method
    seeds = f", {s['seeds']} seed{'s' if s['seeds'] != 1 else ''}" if s["seeds"] else ""
    link = row.path.relative_to(readme_dir).as_posix()
    return (f"[{s['success_rate']['pooled'] * 100:.0f} % · {_num(s['plan_length']['mean'])}]({link}) "
            f"({preset_label(m)}{seeds})")


def render_overview(root: Path, tables: dict[str, dict[str, list[Row]]]) -> list[str]:
    """One row per method, one column per env: success and mean plan length of each `test` submission."""
    envs = [env for env in BENCHMARK_ENVS if OVERVIEW_SPLIT in tables.get(env, {})]
    if not envs:
        return []
    cells: dict[str, dict[str, list[str]]] = {}
    names: dict[str, str] = {}
    for env in envs:
        # by preset, then in the section's order (ranked before unranked, ...)
        for row in sorted(tables[env][OVERVIEW_SPLIT], key=lambda r: r.sub.method.preset):
            m = row.sub.method
            names.setdefault(m.name, m.display_name or m.name)
            cells.setdefault(m.name, {}).setdefault(env, []).append(_overview_cell(row, root))
    known = [name for name in METHOD_CARDS if name in cells]
    order = known + sorted(set(cells) - set(known))
    out = [
        f"## At a glance: split `{OVERVIEW_SPLIT}`\n",
        "Success and plan length (env steps, mean over training seeds; a failure counts the step limit) of "
        f"every valid `{OVERVIEW_SPLIT}` submission, one per line with its preset and number of training "
        "seeds; – marks an env with none. Confidence intervals, tracks and the other splits are in the sections "
        "below.\n",
        "| method | " + " | ".join(BENCHMARK_ENVS[env].display_name for env in envs) + " |",
        "|---|" + "|".join("---" for _ in envs) + "|",
    ]
    for name in order:
        row_cells = ["<br>".join(cells[name].get(env, [])) or "–" for env in envs]
        out.append(f"| {names[name]} | " + " | ".join(row_cells) + " |")
    out.append("")
    return out


def render_markdown(
    root: Path,
    tables: dict[str, dict[str, list[Row]]],
    rejected: list[Report],
    notes: list[str],
    plots: dict[tuple[str, str], list[Path]],
) -> str:
    out = [INTRO]
    if not tables:
        out.append("_No valid submissions yet._\n")
    out.extend(render_overview(root, tables))
    for env, splits in sorted(tables.items()):
        out.append(f"## {BENCHMARK_ENVS[env].display_name} (`{env}`)\n")
        for split, rows in splits.items():
            sub = rows[0].sub
            kwargs = ", ".join(f"{k}={v}" for k, v in sub.benchmark.env_kwargs.items()) or "default env"
            out.append(
                f"### split `{split}` v{sub.protocol.split_version} ({len(sub.protocol.task_seeds)} tasks, "
                f"{kwargs}, max {sub.benchmark.max_episode_steps} steps)\n"
            )
            out.append("| " + " | ".join(HEADER) + " |")
            out.append("|" + "|".join("---" for _ in HEADER) + "|")
            for row in rows:
                out.append("| " + " | ".join(_cells(row, root)) + " |")
            out.append("")
            for png in plots.get((env, split), []):
                out.append(f"![{png.stem}]({png.relative_to(root).as_posix()})")
            out.append("")
    if rejected:
        out.append("## Rejected files\n")
        out.append(
            "These files are not valid submissions (`python -m slap_bench.leaderboard validate FILE` lists "
            "every error); they are not ranked.\n"
        )
        for rep in rejected:
            path = Path(rep.file)
            shown = path.relative_to(root).as_posix() if path.is_relative_to(root) else rep.file
            out.append(
                f"- `{shown}`: {len(rep.errors) + rep.dropped} error(s), first: "
                + "; ".join(f"`{e.path or '<root>'}` [{e.rule}] {e.message}" for e in rep.errors[:3])
            )
        out.append("")
    if notes:
        out.append("## Notes\n")
        out.extend(f"- {n}" for n in notes)
        out.append("")
    return "\n".join(out).rstrip() + "\n"


# ---- plots ------------------------------------------------------------------------------------------------
def _label(row: Row) -> str:
    return f"{row.sub.method.name} · {row.sub.method.preset} · {row.path.stem}"


def _png(fig: Any) -> bytes:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110, bbox_inches="tight", metadata={"Software": None})
    return buffer.getvalue()


def render_plots(env: str, split: str, rows: list[Row], out_dir: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    labels = [_label(r) for r in rows]
    height = max(2.0, 0.45 * len(rows) + 1.2)

    fig, ax = plt.subplots(figsize=(8, height))
    for k, r in enumerate(rows):
        pl = r.stats["plan_length"]
        lo, hi = pl["ci95"]
        ax.errorbar(
            [pl["iqm"]],
            [k],
            xerr=[[pl["iqm"] - lo], [hi - pl["iqm"]]],
            fmt="o",
            capsize=4,
            color="C1" if r.is_reference else "C0",
        )
        if pl["std"] is not None:
            ax.plot([pl["mean"]], [k], marker="x", color="0.4", linestyle="none")
    ax.set_yticks(range(len(rows)), labels)
    ax.invert_yaxis()
    ax.set_xlabel("plan length (env steps): IQM with 95 % stratified-bootstrap CI; x = mean over seeds")
    ax.set_title(f"{env} / {split}: plan length (lower is better)")
    ax.grid(axis="x", alpha=0.3)
    written.append(_save(fig, out_dir / f"{split}_plan_length.png"))
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for k, r in enumerate(rows):
        pl = r.stats["plan_length"]
        x = max(r.stats["train_env_steps"]["mean"], 1.0)
        lo, hi = pl["ci95"]
        ax.errorbar(
            [x],
            [pl["iqm"]],
            yerr=[[pl["iqm"] - lo], [hi - pl["iqm"]]],
            fmt="o",
            capsize=4,
            color=f"C{k % 10}",
            label=labels[k],
        )
    ax.set_xscale("log")
    ax.set_xlabel("train env steps per seed (log; 1 = no training)")
    ax.set_ylabel("plan length IQM [95 % CI]")
    ax.set_title(f"{env} / {split}: plan length vs training compute")
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small", loc="best")
    written.append(_save(fig, out_dir / f"{split}_plan_length_vs_steps.png"))
    plt.close(fig)

    funnel = [r for r in rows if r.stats["shortcut_counts"]]
    if funnel:
        keys = ("candidates", "pruned", "learned", "used")
        fig, ax = plt.subplots(figsize=(7, 4))
        width = 0.8 / len(funnel)
        for k, r in enumerate(funnel):
            values = [r.stats["shortcut_counts"][key] for key in keys]
            xs = [i + (k - (len(funnel) - 1) / 2) * width for i in range(len(keys))]
            ax.bar(xs, values, width=width, label=_label(r))
        ax.set_xticks(range(len(keys)), ["candidates", "after pruning", "learned", "used at eval"])
        ax.set_ylabel("shortcuts (mean over seeds)")
        ax.set_title(f"{env} / {split}: shortcut funnel")
        ax.legend(fontsize="small")
        ax.grid(axis="y", alpha=0.3)
        written.append(_save(fig, out_dir / f"{split}_shortcut_funnel.png"))
        plt.close(fig)
    return written


def _save(fig: Any, path: Path) -> Path:
    atomic_write_bytes(path, _png(fig))
    return path


def render(root: Path, plots: bool = True) -> tuple[Path, list[Report]]:
    """Write ``root/README.md`` (and ``root/<env>/plots/*.png``); return its path and the rejected reports."""
    tables, rejected, notes = collect(root)
    images: dict[tuple[str, str], list[Path]] = {}
    if plots:
        for env, splits in tables.items():
            for split, rows in splits.items():
                images[(env, split)] = render_plots(env, split, rows, root / env / PLOT_DIR)
    readme = root / "README.md"
    atomic_write_bytes(readme, render_markdown(root, tables, rejected, notes, images).encode())
    return readme, rejected


INTRO = f"""# slap_bench leaderboard

Generated by `python -m slap_bench.leaderboard render` from the submissions in `leaderboards/<env>/*.json`
(do not edit by hand). Every number is recomputed from the submitted episodes; submitted summaries are
ignored. Schema: [`schema/submission-v1.json`](schema/submission-v1.json) (generated from
`slap_bench/leaderboard/schema.py`).

## How to submit

```bash
python -m slap_bench.run --method slap --env obstacle2d --seed 0 1 2 3 4 --preset default --out runs
python -m slap_bench.leaderboard validate runs/obstacle2d/slap/default/results.json
python -m slap_bench.leaderboard certify runs/obstacle2d/slap/default/results.json --sample 10 \\
    -o leaderboards/obstacle2d/slap-default.json
python -m slap_bench.leaderboard render
```

A submission is one method on one env and one frozen evaluation split, with every episode of every training
seed: the exact float32 actions (base64) and their sha256, plan length, success, planning time, the abstract
plan and the shortcuts used. `validate` checks the schema and then the rules listed in
`slap_bench/leaderboard/validate.py` (frozen task seeds and their hash, episode counts, plan-length bounds,
action hashes, unique training seeds, track rules); it exits 0 only if every file is valid. `certify`
re-executes a seeded sample of episodes on the CPU and records the result, bound to the file's content hash.
Seeds trained apart (one per machine, or one per session) are one entry after `merge A.json B.json -o NEW.json`,
which refuses sources that differ in anything but their runs (method, config, code commit, software,
protocol, hardware) and records each source's hash and command; certify the merged file.
A method of your own runs under the same harness as `--method module:ClassName`, with its inputs declared
in a card that sets its track: [`docs/adding_a_method.md`](../docs/adding_a_method.md).

## Tracks

Submissions are compared within a track, derived from the `method.uses` flags (a method that does not use
abstractions cannot use the planner; shortcut data needs the planner):

{chr(10).join(f"- `{t.name}`: {t.description}" for t in TRACKS)}

## Metrics and statistics

- **Unit of replication**: the training seed. Ranked: a method that trains, with >= {MIN_SEEDS_TO_RANK} seeds,
  or a method without training (one run, no train seed; deterministic).
- **Success**: pooled over all episodes, with the Wilson score 95 % interval.
- **Plan length**: executed env steps; a failed episode counts the env's step limit. IQM over the
  (seed × task) matrix with a 95 % percentile stratified-bootstrap CI (strata = tasks, 10 000 resamples,
  `np.random.default_rng(0)`), and mean ± std over the per-seed means (for comparison with the paper).
  The CI reflects variation across training seeds, so a single-run method's CI is a point.
- **Relative path length vs Pure Planning**: `1 − L / L_pure_planning`, paired by task seed against the Pure
  Planning submission of the same split (same preset if there is one); ↓ = shorter plans. Pairs where either
  side failed are excluded and counted. IQM [95 % CI] as above.
- **Planning time**: mean wall clock of planning per episode (hardware dependent). **Train env steps**: env
  steps of training per seed (pruning rollouts, PPO, graph building on training tasks).
- **commit**: the code commit (`*`: uncommitted changes in the work tree).
"""
