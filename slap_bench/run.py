"""``python -m slap_bench.run``: train (or load) and evaluate methods on an environment's test split.

Example::

    python -m slap_bench.run --method slap pure_planning --env obstacle2d --seed 0 --preset default

Writes ``OUT/<env>/<method>/<preset>/results.json`` (``results_<split>.json`` for other splits, and
``results_custom.json`` for ``--task-seeds``, so a custom run is never taken for a rerun of the test split;
never overwriting: a new run gets ``results.1.json``)
with one record per episode and the run's provenance, and prints a summary table. Each episode is also
appended to ``<seed dir>/episodes/*.jsonl`` as soon as it ends: rerunning a stopped command resumes its
evaluation from there (``harness.episode_log``); the results' ``wall_clock_s`` then counts the last
invocation only, while each episode keeps its own ``planning_time_s``.
"""

from __future__ import annotations

import argparse
import datetime as dt
import statistics
import sys
import time
from pathlib import Path
from typing import Any

from slap_bench.harness.envs import ENVS
from slap_bench.harness.episode_log import EpisodeLog, fingerprint
from slap_bench.harness.method import Method, RunContext
from slap_bench.harness.methods import METHODS, get_method, method_card
from slap_bench.harness.presets import PRESETS
from slap_bench.harness.results import (
    checkpoint_sha256,
    code_state,
    episode_record,
    make_submission,
    next_free_path,
    provenance,
    run_record,
)
from slap_bench.harness.splits import SPLITS, get_split
from slap_bench.io import CorruptFileError, atomic_write_json, plain
from slap_bench.leaderboard.registry import BENCHMARK_ENVS, derive_track
from slap_bench.planning.planner import parse_planner_overrides

EXIT_BAD_INPUT = 2


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid seed {text!r}: seeds are non-negative integers") from None
    if value < 0 or value >= 2**31:
        raise argparse.ArgumentTypeError(f"invalid seed {value}: seeds must be in [0, 2**31)")
    return value


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid value {text!r}: expected a positive integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"invalid value {value}: expected a positive integer")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m slap_bench.run", description=__doc__.split("\n\n")[0])
    parser.add_argument("--method", nargs="+", metavar="METHOD",
                        help=f"one or more of: {', '.join(sorted(METHODS))}, or a method of your own as "
                             "module:ClassName (docs/adding_a_method.md)")
    parser.add_argument("--env", choices=sorted(ENVS), metavar="ENV", help=f"one of: {', '.join(sorted(ENVS))}")
    parser.add_argument("--preset", default="default", metavar="PRESET",
                        help="smoke | default | paper, and some baselines' own: gpu (3-D envs, physx_cuda), paper_batched, "
                             "paper_1e7 (see slap_bench/harness/presets.py; baselines: baselines/presets.py)")
    parser.add_argument("--seed", nargs="+", type=_seed, default=[0], metavar="S", help="training seeds")
    parser.add_argument("--split", default="test", help="evaluation split (default: test)")
    parser.add_argument("--task-seeds", nargs="+", type=_seed, default=None, metavar="T",
                        help="evaluate on these task seeds instead of the split (results_custom.json)")
    parser.add_argument("--planner", nargs="+", default=[], metavar="FIELD=VALUE",
                        help="change PlannerConfig fields at evaluation only, e.g. compare_options=true (methods "
                             "that plan; the trained model is the preset's, and the results record the change)")
    parser.add_argument("--out", type=Path, default=Path("runs"), help="output folder (default: runs/)")
    parser.add_argument("--workers", type=_positive, default=2, help="parallel processes for shortcut training and planner evaluation")
    parser.add_argument("--video", type=int, default=0, metavar="N", help="record the first N episodes to MP4")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    parser.add_argument("--list", action="store_true",
                        help="list the methods (with their leaderboard track), the envs with their splits, and each "
                             "method's presets on --env (or on every env), then exit")
    return parser


def _fail(parser: argparse.ArgumentParser, message: str) -> None:
    parser.print_usage(sys.stderr)
    print(f"{parser.prog}: error: {message}", file=sys.stderr)
    raise SystemExit(EXIT_BAD_INPUT)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.list:
        print(listing(args.env))
        return 0
    missing = [flag for flag, value in (("--method", args.method), ("--env", args.env)) if not value]
    if missing:
        _fail(parser, f"the following arguments are required: {', '.join(missing)} (--list shows the choices)")
    methods: dict[str, Method] = {}  # by name (a method of your own is given as module:ClassName)
    for spec in args.method:
        try:
            method = get_method(spec)
        except ValueError as exc:
            _fail(parser, f"argument --method: {exc}")
        if method.name in methods:
            _fail(parser, f"method {method.name!r} is given twice in --method {args.method}")
        methods[method.name] = method
    for method_name, method in methods.items():
        valid = _presets(method, args.env)
        if args.preset not in valid:
            owner = "" if valid is PRESETS[args.env] else f" of method {method_name}"
            _fail(parser, f"unknown preset {args.preset!r} for env {args.env}{owner}; valid presets: {sorted(valid)}")
    if len(set(args.seed)) != len(args.seed):
        _fail(parser, f"duplicate training seeds in --seed {args.seed}")
    if args.video < 0:
        _fail(parser, f"--video must be >= 0, got {args.video}")
    try:
        split = get_split(args.env, args.split)
    except KeyError as exc:
        _fail(parser, str(exc.args[0]))
    try:
        planner_overrides = parse_planner_overrides(args.planner)
    except ValueError as exc:
        _fail(parser, f"--planner: {exc}")
    if planner_overrides:
        planning = sorted(name for name, m in METHODS.items() if m.plans)
        for method_name, method in methods.items():
            if not method.plans:
                _fail(parser, f"--planner: method {method_name} does not plan; it applies to: {', '.join(planning)}")
    env_spec = ENVS[args.env]
    task_seeds = list(args.task_seeds) if args.task_seeds else list(split.task_seeds)
    custom = bool(args.task_seeds)
    split_name = "custom" if custom else args.split  # names the results file and the episode log
    train_split = get_split(args.env, "train")
    setups = {}  # method -> (its preset, its training tasks); each method may have its own presets
    for method_name, method in methods.items():
        preset = _presets(method, args.env)[args.preset]
        train_seeds = list(train_split.task_seeds[: preset.num_train_tasks])
        if set(task_seeds) & set(train_seeds):
            _fail(parser, f"task seeds {sorted(set(task_seeds) & set(train_seeds))} are training tasks; "
                          f"evaluate on held-out seeds")
        why = preset.unavailable() if hasattr(preset, "unavailable") else None
        if why is not None:
            _fail(parser, f"preset {args.preset!r} of method {method_name} cannot run here: {why}")
        setups[method_name] = (preset, train_seeds)
    command = [Path(sys.executable).name, "-m", "slap_bench.run", *(argv if argv is not None else sys.argv[1:])]
    code = code_state()  # read before the run: files may change while it trains
    summaries: dict[str, dict[str, Any]] = {}
    per_task: dict[str, dict[int, list[int]]] = {}
    written = []
    try:
        for method_name, method in methods.items():
            preset, train_seeds = setups[method_name]
            config = _config(preset, planner_overrides)
            started_at, started = dt.datetime.now(dt.timezone.utc), time.perf_counter()
            run_dir = args.out / args.env / method_name / args.preset
            seeds = args.seed if method.needs_training else args.seed[:1]
            runs = []
            for seed in seeds:
                ctx = RunContext(args.env, preset, env_spec.system_factory(), train_seeds, seed,
                                 run_dir / f"seed{seed}", args.workers, not args.no_progress,
                                 eval_system_factory=env_spec.system_factory(**dict(split.env_kwargs)),
                                 planner_overrides=planner_overrides)
                print(f"[{method_name}] seed {seed}: training" if method.needs_training else f"[{method_name}]",
                      flush=True)
                report = method.train(ctx)
                video_dir = run_dir / f"seed{seed}" / "videos" if args.video else None
                library = getattr(method, "library_dir", None)
                manifest = library(ctx) / "manifest.json" if library is not None else None
                log = _episode_log(ctx.out_dir, split_name, method_name,
                                   preset, config, args.env, dict(split.env_kwargs), train_seeds, seed, report,
                                   checkpoint_sha256(manifest), code)
                logged = log.load()
                recorded = set(task_seeds[: args.video])  # rerun: their videos are made during the episode
                todo = [t for t in task_seeds if t not in logged or t in recorded]
                if len(todo) < len(task_seeds):
                    print(f"[{method_name}] seed {seed}: {len(task_seeds) - len(todo)} of {len(task_seeds)} "
                          f"episodes resumed from {log.path}", flush=True)
                fresh: dict[int, dict[str, Any]] = {}

                def log_episode(episode: Any, fresh: dict[int, dict[str, Any]] = fresh, log: Any = log) -> None:
                    fresh[episode.task_seed] = record = episode_record(episode)
                    log.append(record)

                ctx.on_episode = log_episode
                for episode in method.evaluate(ctx, todo, video_dir, args.video):
                    if episode.task_seed not in fresh:  # a method that does not report episodes as they end
                        log_episode(episode)
                records = [fresh[t] if t in fresh else logged[t] for t in task_seeds]
                runs.append(run_record(seed if method.needs_training else None, report, records,
                                       _shortcut_counts(report, records), checkpoint_sha256(manifest)))
                for r in records:
                    per_task.setdefault(method_name, {}).setdefault(r["task_seed"], []).append(r["plan_length"])
            system = env_spec.system_factory(**dict(split.env_kwargs))()
            results = make_submission(
                method={"name": method_name, "description": method.description, "preset": preset.name,
                        "preset_description": preset.description, "config": config},
                env=args.env, env_id=env_spec.env_id, env_kwargs=system.env_kwargs,
                max_episode_steps=system.max_episode_steps,
                split={"name": split_name,
                       "version": None if custom else split.version, "task_seeds": task_seeds},
                train_task_seeds=train_seeds, runs=runs,
                provenance=provenance(command, started_at, time.perf_counter() - started, code),
                card=method_card(method),
            )
            name = "results.json" if split_name == "test" else f"results_{split_name}.json"
            path = next_free_path(run_dir / name)
            atomic_write_json(path, results)
            written.append(path)
            summaries[method_name] = results
    except (CorruptFileError, FileExistsError) as exc:
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    _print_table(summaries, per_task)
    for path in written:
        print(f"wrote {path}")
    return 0


def listing(env: str | None = None) -> str:
    """What ``--list`` prints: methods with their track, envs with their splits, and presets per method on
    ``env`` (every env if None)."""
    envs = [env] if env else sorted(ENVS)
    lines = ["methods (leaderboard track):"]
    for name in sorted(METHODS):
        card = method_card(METHODS[name])
        lines.append(f"  {name:<18} {card.display_name if card else name} ({derive_track(card.uses) if card else '-'})")
    lines.append("  module:ClassName   a method of your own (docs/adding_a_method.md)")
    lines.append("envs (splits: tasks):")
    for name in envs:
        bench = BENCHMARK_ENVS.get(name)
        title = f"{bench.display_name}, max {bench.max_episode_steps} steps" if bench else ENVS[name].env_id
        splits = ", ".join(f"{s}: {len(get_split(name, s).task_seeds)}" for s in sorted(SPLITS[name]))
        lines.append(f"  {name:<18} {title}; {splits}")
    presets = {(m, e): set(_presets(METHODS[m], e)) for m in METHODS for e in envs}
    common = set.intersection(*presets.values())
    order = {"smoke": 0, "default": 1, "paper": 2}
    lines.append(f"presets: {', '.join(sorted(common, key=lambda p: (order.get(p, 3), p)))} for every method"
                 f"{' on ' + env if env else ''}; besides:")
    for method_name in sorted(METHODS):
        extra: dict[str, list[str]] = {}
        for e in envs:
            for preset in sorted(presets[method_name, e] - common):
                extra.setdefault(preset, []).append(e)
        if extra:
            lines.append(f"  {method_name:<18} " + "; ".join(f"{p} on {', '.join(es)}" for p, es in extra.items()))
    return "\n".join(lines)


def _shortcut_counts(report: dict[str, Any], records: list[dict[str, Any]]) -> dict[str, int] | None:
    if "candidates" not in report:
        return None
    used = {sid for r in records for sid in r["shortcuts_used"]}
    return {"candidates": report["candidates"], "pruned": report["pruned"], "learned": report["learned"],
            "used": len(used)}


def _episode_log(seed_dir: Path, split: str, method: str, preset: Any, config: dict[str, Any], env: str,
                 env_kwargs: dict[str, Any], train_seeds: list[int], seed: int, report: dict[str, Any],
                 checkpoint: str | None, code: tuple[str | None, bool | None]) -> EpisodeLog:
    """The log of finished episodes for these inputs (``harness.episode_log``): a rerun resumes from it."""
    volatile = {"resumed", "wall_clock_s"}  # differ between a run and its resumption, not in what it trained
    trained = {k: v for k, v in (report or {}).items() if k not in volatile}
    key = fingerprint(method=method, preset=preset.name, config=config, env=env, env_kwargs=env_kwargs,
                      train_seeds=train_seeds, seed=seed, trained=trained, checkpoint=checkpoint, code=list(code))
    return EpisodeLog(seed_dir / "episodes" / f"{method}-{split}-{key}.jsonl")


def _presets(method: Any, env: str) -> dict[str, Any]:
    """A method's presets for ``env``: its own (baselines) or SLAP's (slap_bench/harness/presets.py)."""
    own = getattr(method, "presets", None)
    return own(env) if own is not None else PRESETS[env]


def _config(preset: Any, planner_overrides: dict[str, Any]) -> dict[str, Any]:
    """The preset's config, verbatim, and any ``--planner`` changes under ``planner_overrides``."""
    if hasattr(preset, "record"):  # a baseline preset records its own config
        config = preset.record()
    else:
        config = {"num_train_tasks": preset.num_train_tasks, **plain(preset.slap)}
    return {**config, "planner_overrides": planner_overrides} if planner_overrides else config


def _print_table(summaries: dict[str, dict[str, Any]], per_task: dict[str, dict[int, list[int]]]) -> None:
    header = f"{'method':<17} {'runs':>4} {'success':>8} {'plan length':>16} {'plan time s':>11} {'shortcuts c/p/l/u':>18}"
    print("\n" + header + "\n" + "-" * len(header))
    for name, res in summaries.items():
        s = res["summary"]
        counts = [r["shortcut_counts"] for r in res["runs"] if r["shortcut_counts"]]
        c = "/".join(str(round(statistics.fmean(x[k] for x in counts), 1)) for k in ("candidates", "pruned", "learned", "used")) if counts else "-"
        print(f"{name:<17} {len(res['runs']):>4} {s['success_rate']:>8.0%} "
              f"{s['plan_length_mean']:>9.1f} ± {s['plan_length_std']:<4.1f} {s['planning_time_s_mean']:>11.2f} {c:>18}")
    if "slap" in per_task and "pure_planning" in per_task:
        pp = {t: statistics.fmean(v) for t, v in per_task["pure_planning"].items()}
        rel = [1 - statistics.fmean(v) / pp[t] for t, v in per_task["slap"].items() if t in pp]
        if rel:
            print(f"\nSLAP plan length relative to Pure Planning (paired by task): "
                  f"{statistics.fmean(1 - r for r in rel):.2f}x  (-{statistics.fmean(rel):.0%})")


if __name__ == "__main__":
    raise SystemExit(main())
