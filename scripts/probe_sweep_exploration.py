"""How often random actions, and SLAP's per-shortcut PPO, push toys into the bin with the held wiper.

    python scripts/probe_sweep_exploration.py                          # task 0, 40 rollouts per noise
    python scripts/probe_sweep_exploration.py --tasks 0 1 2 --rollouts 100 --noise iid ou
    python scripts/probe_sweep_exploration.py --noise planar_ou planar_repeat100          # tool-plane noise
    python scripts/probe_sweep_exploration.py --tasks 0 1 2 3 4 5 6 7 8 9 --rollouts 0 --train-toys 3
                                                      # PPO on the 3-toy sweep, pruning bypassed
    python scripts/probe_sweep_exploration.py --tasks 0 1 2 3 4 5 6 7 8 9 --rollouts 0 --train-toys 1 \
        --train-actions tool_plane                    # ... on the 1-toy push, the policy sliding the tool

Cleanup Table's sweep shortcut starts where Reach(wiper) and Grasp(wiper) leave the robot: the wiper held
low on the -y half, every toy on the table between it and the bin. Pruning keeps a shortcut only if
random rollouts (``t_rollout`` = 300 steps of the shared joint-delta action box, gripper command kept)
reach its exact target abstract state at least ``k_rollout`` times in ``n_rollout``.

The rollout probe runs such rollouts from that state under several kinds of random actions and prints,
per kind, a histogram of the most toys that were in the bin at once (checked every 10 steps and at the
end) and how many rollouts had all of them there. It also asks whether a rollout that gets one toy into
the bin reaches the *one-toy push* shortcut's exact target (the start state with only that toy moved from
the table into the bin: ``exact_one_toy_push`` counts such rollouts), and, at the checks where one toy is in
the bin but the state is not that target, which atoms differ (``one_toy_mismatches``: ``+atom`` holds but
the target lacks it, ``-atom`` the target needs it; the 8 most frequent, counted per check).
``wiper_held_throughout`` counts the rollouts that still hold the wiper at every check. The kinds of random
actions:

- ``iid``: a fresh uniform action every step (what pruning uses);
- ``repeatK``: a uniform action held for K steps (temporally extended exploration);
- ``ou``: an Ornstein-Uhlenbeck process (``x <- 0.9 x + 0.45 N(0, 1)``, clipped to the box);
- ``planar_<kind>`` (``planar_iid``, ``planar_repeat50``, ...): the same processes in ``[-1, 1]^2`` through
  the Panda tasks' ``tool_plane`` action map (``tasks/panda/tool_plane.py``): a TCP displacement
  of at most ``TOOL_PLANE_STEP`` m per step in x and y at the start state's height and yaw, turned into a
  joint-delta action of the shared box by one IK step. This asks whether shortcut policies acting in
  that map (``SlapConfig.shortcut_actions``) would let random exploration find the sweep.

``--train-toys N`` then trains SLAP's shortcut PPO (the Cleanup ``default`` preset's settings: 300-step
episodes, 4 envs, rollout 300, batch 100, its step budget, give-up rule and evaluation) on the shortcut from
that state to "the first N toys in the bin, the wiper still held", from the states of all the probed tasks,
as if pruning had kept it; ``--train-actions tool_plane`` gives that policy the Panda tasks' tool-plane
action map (``tasks/panda/tool_plane.py``) instead of joint deltas. One JSON line each.
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import functools
import json
import tempfile
import time
from collections.abc import Sequence

import numpy as np

from slap_bench.abstractions.structs import AbstractState, GroundAtom
from slap_bench.harness.presets import PRESETS
from slap_bench.harness.splits import get_split
from slap_bench.planning.planner import option_controller_factory
from slap_bench.planning.simulation import run_controller
from slap_bench.shortcuts.mdp import grip_command, shortcut_actions
from slap_bench.shortcuts.training import TrainingJob, train_shortcut
from slap_bench.tasks.cleanup_table.system import CleanupTableSystem

NOISE_KINDS = ("iid", "repeat10", "repeat25", "ou", "planar_iid", "planar_ou")


def wiper_held_state(system: CleanupTableSystem, env: object, task_seed: int) -> tuple[np.ndarray, AbstractState]:
    """Reset to a task and run the options Reach(wiper), Grasp(wiper, table); the state and its atoms."""
    system.reset(env, task_seed)  # type: ignore[arg-type]
    controllers = option_controller_factory(system)
    for name in ("Reach", "Grasp"):
        atoms = system.abstract_state(env)  # type: ignore[arg-type]
        op = next(op for op in system.ground_operators
                  if op.name == name and "wiper" in [o.name for o in op.objects] and op.applicable(atoms))
        if not run_controller(system, env, controllers(op)(), op.apply(atoms), 100).reached:  # type: ignore[arg-type]
            raise RuntimeError(f"task {task_seed}: {op} did not reach its target")
    return system.get_state(env)[0], system.abstract_state(env)  # type: ignore[arg-type]


def random_action(kind: str, t: int, previous: np.ndarray, ou: np.ndarray, rng: np.random.Generator,
                  low: np.ndarray, high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The next random action of ``kind`` and the updated OU state."""
    if kind == "iid":
        return rng.uniform(low, high), ou
    if kind.startswith("repeat"):
        return (rng.uniform(low, high) if t % int(kind[len("repeat"):]) == 0 else previous), ou
    if kind == "ou":
        ou = 0.9 * ou + 0.45 * rng.normal(size=low.shape)
        return np.clip(ou, low, high), ou
    raise ValueError(f"unknown noise {kind!r}; valid: {', '.join(NOISE_KINDS)} (repeatK for any K)")


def probe_rollouts(system: CleanupTableSystem, env: object, start: np.ndarray, kind: str, rollouts: int,
                   steps: int, seed: int, source: AbstractState) -> dict[str, object]:
    low, high = system.action_space.low, system.action_space.high
    bin_ = next(o for o in system.objects if o.name == "bin")
    in_bin = [system.atom_table.index[GroundAtom("On", (o, bin_))] for o in system.movables if o.name != "wiper"]
    one_toy = [sweep_target(system, source, 1, k) for k in range(len(in_bin))]  # each toy pushed in alone
    exact = 0  # rollouts in which some one-toy push target held exactly at a check
    robot, wiper = (next(o for o in system.objects if o.name == n) for n in ("robot", "wiper"))
    holding = system.atom_table.index[GroundAtom("Holding", (robot, wiper))]
    kept = 0  # rollouts that still hold the wiper at every check
    mismatch: collections.Counter[str] = collections.Counter()  # one toy in the bin, yet not its exact target
    system.set_state(env, start[None])  # type: ignore[arg-type]
    grip = grip_command(system, system.perceive(env))  # type: ignore[arg-type]
    planar = shortcut_actions(system, "tool_plane") if kind.startswith("planar_") else None
    if planar is not None:
        low, high = -np.ones(planar.dim), np.ones(planar.dim)
    rng = np.random.default_rng(seed)
    most: list[int] = []
    started = time.perf_counter()
    for _ in range(rollouts):
        system.set_state(env, start[None])  # type: ignore[arg-type]
        if planar is not None:
            planar.reset(system.perceive(env))  # type: ignore[arg-type]
        action, ou, best, hit, held = rng.uniform(low, high), np.zeros_like(low), 0, False, True
        for t in range(steps):
            action, ou = random_action(kind.removeprefix("planar_"), t, action, ou, rng, low, high)
            if planar is not None:
                sent = planar(system.perceive(env), action)  # type: ignore[arg-type]
            else:
                sent = action.astype(np.float32)
                sent[-1] = grip  # pruning's keep_grip: the wiper stays held
            env.step(sent[None])  # type: ignore[attr-defined]
            if t % 10 == 9 or t == steps - 1:
                obs = system.perceive(env)  # type: ignore[arg-type]
                mask = system.atom_masks(obs)[0]
                toys_in = int(mask[in_bin].sum())
                best = max(best, toys_in)
                held &= bool(mask[holding])
                if toys_in == 1:
                    atoms = system.abstract(obs)[0]
                    target = one_toy[int(np.flatnonzero(np.asarray(mask[in_bin]))[0])]
                    hit |= atoms == target
                    mismatch.update([f"+{a}" for a in atoms - target] + [f"-{a}" for a in target - atoms])
        most.append(best)
        exact += hit
        kept += held
    return {"noise": kind, "rollouts": rollouts, "steps": steps,
            "most_toys_in_bin_histogram": np.bincount(most, minlength=len(in_bin) + 1).tolist(),
            "all_toys": int(sum(m == len(in_bin) for m in most)), "exact_one_toy_push": exact,
            "wiper_held_throughout": kept, "one_toy_mismatches": dict(mismatch.most_common(8)),
            "wall_clock_s": round(time.perf_counter() - started, 1)}


def sweep_target(system: CleanupTableSystem, source: AbstractState, n_toys: int,
                 first: int = 0) -> AbstractState:
    """``source`` with toys ``first .. first + n_toys - 1`` moved from the table into the bin."""
    table, bin_ = (next(o for o in system.objects if o.name == n) for n in ("table", "bin"))
    toys = [o for o in system.movables if o.name != "wiper"][first:first + n_toys]
    return frozenset((source - {GroundAtom("On", (t, table)) for t in toys}) | {GroundAtom("On", (t, bin_)) for t in toys})


def probe_training(system: CleanupTableSystem, states: Sequence[np.ndarray], source: AbstractState,
                   n_toys: int, seed: int, actions: str = "joint", steps: int | None = None) -> dict[str, object]:
    slap = PRESETS["cleanup_table"]["default"].slap
    ppo = slap.ppo if steps is None else dataclasses.replace(slap.ppo, total_timesteps=steps)
    target = sweep_target(system, source, n_toys)
    relevant = {a.objects[0] for a in target ^ source}
    with tempfile.TemporaryDirectory() as out:
        factory = functools.partial(CleanupTableSystem, **system.env_kwargs)
        job = TrainingJob(f"sweep{n_toys}", factory, target, np.stack(states),
                          system.policy_objects(relevant), slap.shortcut_horizon, slap.keep_grip,
                          system.action_space.shape[0] - 1, True, ppo, seed, out, actions)
        result = train_shortcut(job)
    return {"toys_in_target": n_toys, "actions": actions, "budget": ppo.total_timesteps,
            "env_steps": result.env_steps, "stopped": result.stopped,
            "train_success": result.train_success, "eval_success": result.eval_success,
            "wall_clock_s": round(result.wall_clock_s, 1)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tasks", nargs="+", type=int, default=[0], help="train-split task seeds")
    parser.add_argument("--rollouts", type=int, default=40, help="random rollouts per task and noise kind")
    parser.add_argument("--steps", type=int, default=300, help="steps per rollout (pruning's t_rollout)")
    parser.add_argument("--noise", nargs="+", default=list(NOISE_KINDS), help=f"kinds of random actions: {NOISE_KINDS}")
    parser.add_argument("--train-toys", type=int, default=0, help="also train PPO on the N-toy sweep (0: no)")
    parser.add_argument("--train-actions", default="joint", choices=("joint", *CleanupTableSystem.policy_action_kinds),
                        help="the trained policy's action map (tool_plane: the tool slides at its height)")
    parser.add_argument("--train-steps", type=int, help="PPO env steps (default: the preset's per-shortcut budget)")
    parser.add_argument("--friction", type=float, help="the task's friction kwarg (default: the task's 0.9)")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    train = set(get_split("cleanup_table", "train").task_seeds)
    if bad := [t for t in args.tasks if t not in train]:
        parser.error(f"tasks {bad} are not in the train split (seeds {min(train)}..{max(train)})")
    for kind in args.noise:
        base = kind.removeprefix("planar_")
        if base not in ("iid", "ou") and not (base.startswith("repeat") and base[len("repeat"):].isdigit()):
            parser.error(f"unknown noise {kind!r}; valid: {', '.join(NOISE_KINDS)} (repeatK for any K, planar_ before any)")
    system = CleanupTableSystem(**({} if args.friction is None else {"friction": args.friction}))
    env = system.make_env(1)
    states, sources = [], []
    for task in args.tasks:
        state, atoms = wiper_held_state(system, env, task)
        states.append(state)
        sources.append(atoms)
        for kind in args.noise if args.rollouts > 0 else ():
            print(json.dumps({"task": task, **probe_rollouts(system, env, state, kind, args.rollouts, args.steps,
                                                             args.seed, atoms)}), flush=True)
    if args.train_toys:
        if any(s != sources[0] for s in sources):
            raise SystemExit("the probed tasks' wiper-held abstract states differ; train on one task at a time")
        print(json.dumps(probe_training(system, states, sources[0], args.train_toys, 0, args.train_actions,
                                        args.train_steps)), flush=True)


if __name__ == "__main__":
    main()
