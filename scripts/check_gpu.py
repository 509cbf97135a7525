"""Prepared device check of the ManiSkill3 tasks on ``physx_cuda`` with N parallel envs.

    python scripts/check_gpu.py                                  # all three tasks, N = 256 envs each
    python scripts/check_gpu.py --env cluttered_drawer --num-envs 1024
    python scripts/check_gpu.py --cpu                            # CPU fallback: physx_cpu, one env

For each task (``obstacle_tower``, ``cluttered_drawer``, ``cleanup_table``) it prints one JSON line per
check:

- ``build_reset``: the batched env builds and resets to a list of seeds;
- ``seeded_tasks``: env i of the batch holds the task that seed i gives a single-env CPU sim (object
  positions after the settle step, first 8 envs; Cleanup Table's per-env toy meshes included);
- ``initial_atoms``: every env's abstract state, from the batched predicates on the device;
- ``throughput``: env steps/s under random actions, with and without predicate evaluation;
- ``batched_skill``: the skills' motion primitive (bounded damped-least-squares IK steps of a top-down TCP
  pose) brings every env's TCP 6 cm above its first movable object, all envs at once;
- ``partial_reset``: ``System.reset_envs`` restarts some envs on new tasks and leaves the others untouched;
- ``batched_vec_env`` / ``batched_ppo``: the RL baselines' batched vector env restarts finished envs in place,
  and PPO trains on it (env steps/s);
- ``restore_repeatability``: the same random actions from a restored state, twice (exact on the CPU).

Exit code 1 if a check fails.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

import torch

from slap_bench.machine import cuda_missing

TASKS = ("obstacle_tower", "cluttered_drawer", "cleanup_table")
HOVER = 0.06  # m above the object
SEEDED_ENVS = 8  # envs compared with a single-env CPU sim
POS_TOL = 5e-3  # m: the settle step moves objects by less


def log(**row: object) -> None:
    print(json.dumps(row), flush=True)


def _object_xyz(system: Any, state: torch.Tensor) -> torch.Tensor:
    """(B, n_obj, 3) object positions of flat states."""
    return system.state_from_array(state).features["obj"][..., 0:3].detach().cpu()


def _reference_kwargs(env: Any, i: int) -> dict[str, Any]:
    """Env kwargs under which a one-env CPU sim builds env ``i``'s scene (Cleanup Table assigns toy meshes
    per env; a one-env sim always takes its toy list in order)."""
    if not hasattr(env, "toys"):
        return {}
    from slap_bench.tasks.cleanup_table.env import toy_assignment

    return {"toys": [env.toys[j] for j in toy_assignment(env.toys, env.num_toys, env.num_envs)[i]]}


def check_task(name: str, backend: str, n: int, steps: int) -> list[str]:
    """Run every check on one task; the names of the failed checks."""
    from slap_bench.harness.envs import ENVS
    from slap_bench.tasks.panda import ik
    from slap_bench.tasks.panda.env import MAX_JOINT_DELTA, ROBOT_BASE
    from slap_bench.tasks.panda.system import hold_action

    failures: list[str] = []
    t0 = time.perf_counter()
    system = ENVS[name].system_factory(sim_backend=backend)()
    env = system.make_env(n)
    seeds = list(range(n))
    system.reset(env, seeds)
    state = env.get_state_tensor()
    log(task=name, check="build_reset", backend=backend, num_envs=n, state_dim=int(state.shape[1]),
        device=str(env.device), seconds=round(time.perf_counter() - t0, 2))

    k = min(n, SEEDED_ENVS)
    worst = 0.0
    batched = _object_xyz(system, state)
    for i in range(k):
        cpu = ENVS[name].system_factory(sim_backend="physx_cpu", **_reference_kwargs(env, i))()
        ref_env = cpu.make_env(1)
        cpu.reset(ref_env, seeds[i])
        ref = _object_xyz(cpu, ref_env.get_state_tensor())[0]
        ref_env.close()
        worst = max(worst, float((batched[i] - ref).abs().max()))
    ok = worst < POS_TOL
    failures += [] if ok else ["seeded_tasks"]
    log(task=name, check="seeded_tasks", ok=ok, envs_checked=k, max_position_error_m=worst)

    masks = system.atom_table.evaluate(system.state_from_array(state))
    atoms = system.atom_table.to_sets(masks[:k])
    success = env.evaluate()["success"]
    ok = masks.shape == (n, len(system.atom_table)) and all(atoms) and tuple(success.shape) == (n,)
    failures += [] if ok else ["initial_atoms"]
    log(task=name, check="initial_atoms", ok=ok, num_atoms=len(system.atom_table), true_atoms_env0=len(atoms[0]),
        distinct_states_first_envs=len({frozenset(a) for a in atoms}))

    gen = torch.Generator(device=env.device).manual_seed(0)
    for predicates in (False, True):
        if env.gpu_sim_enabled:
            torch.cuda.synchronize()
        start = time.perf_counter()
        for _ in range(steps):
            env.step(torch.rand((n, 8), generator=gen, device=env.device) * 2 - 1)
            if predicates:
                system.atom_table.evaluate(system.perceive(env))
        if env.gpu_sim_enabled:
            torch.cuda.synchronize()
        rate = steps * n / (time.perf_counter() - start)
        log(task=name, check="throughput", predicates=predicates, num_envs=n, steps_per_s=round(rate, 1))

    system.reset(env, seeds)
    robot_names = system.feature_names["robot"]
    tq = slice(robot_names.index("tq0"), robot_names.index("tq6") + 1)
    tcp = slice(robot_names.index("tcp_x"), robot_names.index("tcp_z") + 1)
    base = torch.tensor(ROBOT_BASE, device=env.device, dtype=torch.float64)
    offset = torch.tensor([0.0, 0.0, HOVER], device=env.device, dtype=torch.float64)
    first_movable = 2  # objects of type obj are ordered (two fixed ones, then the movable ones)
    start = time.perf_counter()
    for _ in range(40):
        view = system.perceive(env)
        goal = view.features["obj"][:, first_movable, 0:3].double() + offset
        q_t = view.features["robot"][:, 0, tq].double()
        ref = ik.forward_kinematics(q_t)
        delta = goal - base - ref[0]
        dist = torch.linalg.norm(delta, dim=1, keepdim=True)
        cmd = ref[0] + delta * torch.clamp(0.04 / dist.clamp_min(1e-9), max=1.0)
        rot = ik.top_down_rotation(torch.zeros(n, dtype=torch.float64, device=env.device))
        dq, _, _ = ik.dls_step(q_t, cmd, rot, fk=ref)
        dq = dq * torch.clamp(MAX_JOINT_DELTA / dq.abs().max(dim=1, keepdim=True).values.clamp_min(1e-9), max=1.0)
        grip = torch.as_tensor(hold_action(n)[:, 7:], dtype=dq.dtype, device=env.device)
        env.step(torch.cat([dq / MAX_JOINT_DELTA, grip], 1).float())
    view = system.perceive(env)
    err = torch.linalg.norm(view.features["robot"][:, 0, tcp].double() - view.features["obj"][:, first_movable, 0:3].double()
                            - offset, dim=1)
    frac = float((err < 0.01).double().mean())
    ok = frac > 0.95
    failures += [] if ok else ["batched_skill"]
    log(task=name, check="batched_skill", ok=ok, fraction_within_1cm=frac, median_error_m=float(err.median()),
        seconds=round(time.perf_counter() - start, 2))

    failures += _check_partial_reset(name, system, env, n)

    saved = env.get_state_tensor().clone()
    actions = [torch.rand((n, 8), generator=gen, device=env.device) * 2 - 1 for _ in range(10)]
    runs = []
    for _ in range(2):
        env.set_state(saved)
        for a in actions:
            env.step(a)
        runs.append(env.get_state_tensor().clone())
    diff = float((runs[0] - runs[1]).abs().max())
    log(task=name, check="restore_repeatability", exact=diff == 0.0, max_abs_diff=diff)
    if backend == "physx_cpu" and diff != 0.0:
        failures.append("restore_repeatability")
    env.close()  # one GPU simulator per process at a time: the vector env builds its own
    failures += _check_batched_vec_env(name, system, n)
    return failures


def _check_partial_reset(name: str, system: Any, env: Any, n: int) -> list[str]:
    """``System.reset_envs`` on the odd envs (env 0 on the CPU's one env): they hold the tasks of their new
    seeds (as a one-env CPU sim gives them), and the other envs' states do not change."""
    from slap_bench.harness.envs import ENVS

    idx = list(range(1, n, 2)) or [0]
    new_seeds = [1000 + i for i in idx]
    before = env.get_state_tensor().clone()
    system.reset_envs(env, new_seeds, idx)
    after = env.get_state_tensor()
    kept = [i for i in range(n) if i not in idx]
    kept_diff = float((after[kept] - before[kept]).abs().max()) if kept else 0.0
    xyz = _object_xyz(system, after)
    worst = 0.0
    for i, seed in list(zip(idx, new_seeds, strict=True))[:SEEDED_ENVS]:
        cpu = ENVS[name].system_factory(sim_backend="physx_cpu", **_reference_kwargs(env, i))()
        ref_env = cpu.make_env(1)
        cpu.reset(ref_env, seed)
        worst = max(worst, float((xyz[i] - _object_xyz(cpu, ref_env.get_state_tensor())[0]).abs().max()))
        ref_env.close()
    ok = kept_diff == 0.0 and worst < POS_TOL
    log(task=name, check="partial_reset", ok=ok, reset_envs=len(idx), kept_envs_max_change=kept_diff,
        max_position_error_m=worst)
    return [] if ok else ["partial_reset"]


def _check_batched_vec_env(name: str, system: Any, n: int) -> list[str]:
    """The flat RL baselines' batched vector env (``baselines/vec_env.py``): 20-step episodes under random
    actions, so every env restarts twice in 45 steps (partial resets); then two PPO rollouts and updates."""
    import numpy as np

    from slap_bench.baselines.sb3_utils import SB3PPOConfig, ppo_model
    from slap_bench.baselines.vec_env import BatchedTaskVecEnv

    vec = BatchedTaskVecEnv(system, list(range(100)), n, max_steps=20)
    vec.seed(0)
    obs = vec.reset()
    rng = np.random.default_rng(0)
    ended, finite = 0, bool(np.isfinite(obs).all())
    start = time.perf_counter()
    for _ in range(45):
        obs, _, dones, infos = vec.step(rng.uniform(-1, 1, size=(n, vec.action_space.shape[0])).astype(np.float32))
        ended += int(dones.sum())
        finite &= bool(np.isfinite(obs).all()) and all("terminal_observation" in infos[i] for i in np.flatnonzero(dones))
    rate = 45 * n / (time.perf_counter() - start)
    ok = finite and ended == 2 * n
    log(task=name, check="batched_vec_env", ok=ok, num_envs=n, episodes_ended=ended, expected=2 * n,
        steps_per_s=round(rate, 1))
    cfg = SB3PPOConfig(32 * n, n_envs=n, n_steps=16, batch_size=min(256, 16 * n), n_epochs=1)
    model = ppo_model(vec, cfg, seed=0)
    start = time.perf_counter()
    model.learn(total_timesteps=cfg.total_env_steps)
    log(task=name, check="batched_ppo", num_envs=n, env_steps=int(model.num_timesteps),
        steps_per_s=round(model.num_timesteps / (time.perf_counter() - start), 1))
    vec.close()
    return [] if ok else ["batched_vec_env"]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", nargs="+", default=list(TASKS), choices=TASKS, metavar="ENV",
                        help=f"tasks to check (default: all of {', '.join(TASKS)})")
    parser.add_argument("--num-envs", type=int, default=256)
    parser.add_argument("--steps", type=int, default=100, help="env steps per throughput measurement")
    parser.add_argument("--cpu", action="store_true", help="CPU fallback: physx_cpu with one env")
    args = parser.parse_args(argv)
    if args.num_envs < 1:
        parser.error(f"--num-envs must be at least 1, got {args.num_envs}")

    backend = "physx_cpu" if args.cpu else "physx_cuda"
    n = 1 if args.cpu else args.num_envs
    missing = None if args.cpu else cuda_missing()
    if missing is not None:
        log(check="cuda", ok=False, error=f"{missing}; use --cpu for the CPU fallback")
        return 1
    failures = [f"{name}.{f}" for name in args.env for f in check_task(name, backend, n, args.steps)]
    log(check="done", ok=not failures, failures=failures)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
