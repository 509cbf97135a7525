"""What a SOL run's controller chooses, from its finished model or its training checkpoint.

    python scripts/probe_sol_controller.py runs/bench/obstacle2d/sol/paper_1e7/seed1          # 20 episodes
    python scripts/probe_sol_controller.py OUT/obstacle2d/sol/smoke/seed0 --episodes 2
    python scripts/probe_sol_controller.py RUN0 RUN1 RUN2 --out measurements.json             # with provenance

``RUN`` is a SOL seed folder (``OUT/<env>/sol/<preset>/seed<S>``). The probe loads ``model/policy.pt`` when
the run has finished, else ``model/in_progress.pt`` (a run still training), reports its training so far (env
steps, episodes and how many succeeded), and plays training episodes as training does (sampled choices and
actions, the preset's training tasks, ``train_episode_factor`` times the env's step limit). It prints one
JSON line per run: the success rate, how many controller decisions of each kind it made and their shares of
the decisions and of the env steps (a feasible skill, an infeasible skill's one-step no-op, an option at its
source, an option called off its source: a one-step no-op), and the mean controller return, discounted once
per decision as SOL's controller learns it.

That return is why a controller that rarely reaches the goal can settle on no-ops: an episode that fails
costs the same env steps whatever the controller picks, but spread over more decisions it is discounted more,
so 1-step no-ops make the least negative return (-(1 - gamma^n) / (1 - gamma) for n of them).
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
import torch

from slap_bench.baselines.common import ModelStore, TaskEnv
from slap_bench.baselines.ppo import observation_dim
from slap_bench.baselines.presets import baseline_presets
from slap_bench.baselines.shortcut_data import select_shortcuts
from slap_bench.baselines.sol import SOLAgent, SOLNetwork, option_specs
from slap_bench.harness.envs import ENVS
from slap_bench.harness.splits import get_split
from slap_bench.io import CorruptFileError, sha256_file
from slap_bench.shortcuts.library import load_candidates, parse_atoms

KINDS = ("feasible skill", "infeasible skill (no-op)", "option at its source", "option off its source (no-op)")


def decision_kind(labels: list[str]) -> str:
    """The kind of one controller decision, from the labels of the env steps it made."""
    first = labels[0]
    if first.startswith("noop[option["):
        return KINDS[3]
    if first.startswith("noop["):
        return KINDS[1]
    return KINDS[2] if first.startswith("option[") else KINDS[0]


def load_run(run: Path):
    """(env name, preset, network state, option triples, training so far (env steps, episodes, successes),
    which model, its sha256) of a SOL seed folder."""
    parts = run.resolve().parts
    if len(parts) < 4 or parts[-3] != "sol" or not parts[-1].startswith("seed"):
        raise SystemExit(f"{run} is not a SOL seed folder (expected OUT/<env>/sol/<preset>/seed<S>)")
    env_name, preset_name = parts[-4], parts[-2]
    if env_name not in ENVS:
        raise SystemExit(f"{run}: unknown env {env_name!r}; valid envs: {sorted(ENVS)}")
    presets = baseline_presets("sol", env_name)
    if preset_name not in presets:
        raise SystemExit(f"{run}: unknown sol preset {preset_name!r} for {env_name}; valid presets: {sorted(presets)}")
    model = run / "model"
    manifest = model / "manifest.json"
    if manifest.is_file():  # finished: the options are recorded beside the weights
        try:
            fingerprint = json.loads(manifest.read_text())["fingerprint"]
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise SystemExit(f"{manifest} is not a SOL model manifest ({type(exc).__name__}: {exc})") from None
        store = ModelStore(model, "sol", fingerprint)  # any settings: the probe takes the run's own
        try:
            store.finished()  # format, method and every file's sha256, as a resumed run checks them
            state = store.load_state("policy.pt")
        except CorruptFileError as exc:
            raise SystemExit(str(exc)) from None
        recorded = store.manifest
        meta, report = recorded["meta"], recorded["report"]
        types = meta["object_types"]
        options = [(o["id"], parse_atoms(o["source"], types), parse_atoms(o["target"], types)) for o in meta["options"]]
        history = {"trained_env_steps": int(report["env_steps"]["train"]), "train_episodes": report["train_episodes"],
                   "train_successes": round(report["train_success_rate"] * report["train_episodes"])}
        return env_name, presets[preset_name], state, options, history, "final", recorded["files"]["policy.pt"]
    checkpoint = model / "in_progress.pt"
    if not checkpoint.is_file():
        raise SystemExit(f"{run} holds neither a finished model ({manifest}) nor a training checkpoint ({checkpoint})")
    if not (run / "shortcut_data" / "data.json").is_file():
        raise SystemExit(f"{run}/shortcut_data holds no data.json: the checkpoint's options cannot be rebuilt")
    preset = presets[preset_name]
    candidates, kept, _ = load_candidates(run / "shortcut_data")
    selected = select_shortcuts(candidates, kept, preset.slap, preset.config.max_options)  # as training selects
    try:  # TrainingCheckpoint.load would also check the settings fingerprint; the probe reads a run of any settings
        ck = torch.load(checkpoint, map_location="cpu", weights_only=True)
        state = ck["net"]
        history = {"trained_env_steps": int(ck["env_steps"]), "train_episodes": int(ck["counters"]["episodes"]),
                   "train_successes": int(ck["counters"]["successes"])}
    except Exception as exc:
        raise SystemExit(f"cannot read the training checkpoint {checkpoint} ({type(exc).__name__}: {exc})") from None
    return (env_name, preset, state, [(c.id, c.source, c.target) for c in selected], history, "in_progress",
            sha256_file(checkpoint))


def probe(run: Path, episodes: int, seed: int) -> dict[str, object]:
    env_name, preset, state, option_triples, history, which, digest = load_run(run)
    cfg = preset.config
    factory = ENVS[env_name].system_factory()
    train_seeds = list(get_split(env_name, "train").task_seeds[: preset.num_train_tasks])
    env = TaskEnv(factory, train_seeds, cfg.train_episode_factor * factory().max_episode_steps)
    system = env.system
    options = option_specs(system, option_triples)
    n_skills = len(system.ground_operators)
    net = SOLNetwork(observation_dim(system), len(options), n_skills + len(options), int(system.action_space.shape[0]),
                     cfg.net_arch)
    net.load_state_dict(state)
    net.eval()
    agent = SOLAgent(system, net, options, cfg)
    torch.manual_seed(seed)
    decisions: Counter[str] = Counter()
    env_steps: Counter[str] = Counter()
    successes, returns = 0, []
    labels: list[str] = []  # the env steps of the decision being made
    lengths: list[int] = []  # env steps of each decision of the episode being played

    def step(action: np.ndarray, label: str, shortcut_id: str | None):
        labels.append(label)
        return env.skill_step(action, label)

    def call_end(reached: bool) -> None:
        kind = decision_kind(labels)
        decisions[kind] += 1
        env_steps[kind] += len(labels)
        lengths.append(len(labels))
        labels.clear()

    for i in range(episodes):
        lengths.clear()
        success, _ = agent.run_episode(env.reset_state(seed=seed if i == 0 else None), step, True,
                                       on_call_end=call_end)
        successes += int(success)
        returns.append(-sum(n * cfg.gamma ** k for k, n in enumerate(lengths)))
    n_decisions, n_steps = sum(decisions.values()), sum(env_steps.values())
    return {"run": str(run), "model": which, "model_sha256": digest, **history, "episodes": episodes,
            "success_rate": successes / episodes, "decisions_per_episode": n_decisions / episodes,
            "env_steps_per_episode": n_steps / episodes, "decision_counts": {k: decisions[k] for k in KINDS},
            "decision_shares": {k: round(decisions[k] / n_decisions, 4) for k in KINDS},
            "env_step_shares": {k: round(env_steps[k] / n_steps, 4) for k in KINDS},
            "controller_return_mean": round(float(np.mean(returns)), 2), "gamma": cfg.gamma}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", type=Path, nargs="+", help="SOL seed folders: OUT/<env>/sol/<preset>/seed<S>")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, help="write every row with provenance to this JSON file")
    args = parser.parse_args(argv)

    from slap_bench.harness.results import code_state, provenance
    from slap_bench.io import atomic_write_json

    if args.episodes < 1:
        parser.error(f"--episodes must be at least 1, got {args.episodes}")
    if args.out is not None and args.out.exists():
        parser.error(f"--out {args.out} exists; pass another path")
    started, clock, code = dt.datetime.now(dt.timezone.utc), time.perf_counter(), code_state()
    rows = []
    for run in args.runs:
        rows.append(probe(run, args.episodes, args.seed))
        print(json.dumps(rows[-1]), flush=True)
    if args.out is not None:
        command = ["python", "scripts/probe_sol_controller.py", *(argv if argv is not None else sys.argv[1:])]
        atomic_write_json(args.out, {"measurements": rows,
                                     "provenance": provenance(command, started, time.perf_counter() - clock, code)})
    return 0


if __name__ == "__main__":
    sys.exit(main())
