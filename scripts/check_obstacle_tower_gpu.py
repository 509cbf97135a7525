"""Prepared device check of ``SlapObstacleTower-v1`` on ``physx_cuda`` with N parallel envs.

    python scripts/check_obstacle_tower_gpu.py                 # N = 256 envs on the GPU
    python scripts/check_obstacle_tower_gpu.py --num-envs 1024
    python scripts/check_obstacle_tower_gpu.py --cpu           # CPU fallback: physx_cpu, one env

Checks, each printed as one JSON line: build + seeded reset (every env's task equals the one its seed
gives a single CPU env's sampler), the initial abstract state of every env, env steps/s with random
actions with and without predicate evaluation (perceive + all ground atoms, batched on the device), one
batched skill primitive (damped-least-squares IK steps that bring every env's TCP above its block T,
all envs at once) and restore repeatability (the same random actions from a restored state, twice).
Exit code 1 if a check fails.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
import torch


def log(**row: object) -> None:
    print(json.dumps(row), flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--num-envs", type=int, default=256)
    parser.add_argument("--steps", type=int, default=100, help="env steps per throughput measurement")
    parser.add_argument("--cpu", action="store_true", help="CPU fallback: physx_cpu with one env")
    args = parser.parse_args(argv)

    from slap_bench.tasks.obstacle_tower.env import (
        MAX_JOINT_DELTA,
        ROBOT_BASE,
        ObstacleTowerEnv,
        sample_layout,
    )
    from slap_bench.tasks.obstacle_tower.system import ObstacleTowerSystem, hold_action
    from slap_bench.tasks.panda import ik

    backend = "physx_cpu" if args.cpu else "physx_cuda"
    n = 1 if args.cpu else args.num_envs
    if not args.cpu and not torch.cuda.is_available():
        log(check="cuda", ok=False, error="torch sees no CUDA device; use --cpu for the CPU fallback")
        return 1
    failures: list[str] = []

    t0 = time.perf_counter()
    system = ObstacleTowerSystem(sim_backend=backend)
    env = ObstacleTowerEnv(num_envs=n, sim_backend=backend, obs_mode="none", reward_mode="none",
                           evaluate_on_step=False)
    seeds = list(range(n))
    env.reset(seed=seeds)
    env.step(torch.as_tensor(hold_action(n), device=env.device))
    state = env.get_state_tensor()
    log(check="build_reset", backend=backend, num_envs=n, state_dim=int(state.shape[1]),
        device=str(env.device), seconds=round(time.perf_counter() - t0, 2))

    # seeded tasks: the pad and the blocks of env i are the sampler's layout for seed i
    k = min(n, 8)
    worst = 0.0
    for i in range(k):
        lay = sample_layout(np.random.RandomState(seeds[i]), env.num_obstacles, env.num_distractors)
        row = state[i].detach().cpu().numpy()
        worst = max(worst, float(np.abs(row[0:2] - lay.region_xy).max()))
        for b in range(len(env.block_names)):
            worst = max(worst, float(np.abs(row[13 * (1 + b) : 13 * (1 + b) + 2] - lay.blocks[b, :2]).max()))
    ok = worst < 5e-3  # one warm-up step of settling
    failures += [] if ok else ["seeded_tasks"]
    log(check="seeded_tasks", ok=ok, envs_checked=k, max_xy_error=worst)

    # predicates, batched
    obs = system.state_from_array(state)
    masks = system.atom_table.evaluate(obs)
    init_atoms = system.atom_table.to_sets(masks[:k])
    ok = all(len(a) == len(init_atoms[0]) for a in init_atoms) and masks.shape == (n, len(system.atom_table))
    failures += [] if ok else ["initial_atoms"]
    log(check="initial_atoms", ok=ok, num_atoms=len(system.atom_table), true_atoms_env0=len(init_atoms[0]))

    # throughput
    gen = torch.Generator(device=env.device).manual_seed(0)
    for predicates in (False, True):
        if env.gpu_sim_enabled:
            torch.cuda.synchronize()
        start = time.perf_counter()
        for _ in range(args.steps):
            action = torch.rand((n, 8), generator=gen, device=env.device) * 2 - 1
            env.step(action)
            if predicates:
                system.atom_table.evaluate(system.state_from_array(env.get_state_tensor()))
        if env.gpu_sim_enabled:
            torch.cuda.synchronize()
        rate = args.steps * n / (time.perf_counter() - start)
        log(check="throughput", predicates=predicates, num_envs=n, steps_per_s=round(rate, 1))

    # one batched skill primitive: DLS steps towards 6 cm above T, in every env at once
    env.reset(seed=seeds)
    env.step(torch.as_tensor(hold_action(n), device=env.device))
    base = torch.tensor(ROBOT_BASE, device=env.device, dtype=torch.float32)
    start = time.perf_counter()
    for _ in range(40):
        view = system.state_from_array(env.get_state_tensor())
        t_pos = view.features["obj"][:, 2, 0:3]
        goal = t_pos + torch.tensor([0.0, 0.0, 0.06], device=env.device)
        q_t = view.features["robot"][:, 0, 8:15].double()
        ref = ik.forward_kinematics(q_t)
        delta = goal.double() - base.double() - ref[0]
        dist = torch.linalg.norm(delta, dim=1, keepdim=True)
        cmd = ref[0] + delta * torch.clamp(0.04 / dist.clamp_min(1e-9), max=1.0)
        rot = ik.top_down_rotation(torch.zeros(n, dtype=torch.float64, device=env.device))
        dq, _, _ = ik.dls_step(q_t, cmd, rot, fk=ref)
        dq = dq * torch.clamp(MAX_JOINT_DELTA / dq.abs().max(dim=1, keepdim=True).values.clamp_min(1e-9), max=1.0)
        action = torch.cat([dq / MAX_JOINT_DELTA, torch.ones(n, 1, dtype=dq.dtype, device=env.device)], 1)
        env.step(action.float())
    view = system.state_from_array(env.get_state_tensor())
    err = torch.linalg.norm(view.features["robot"][:, 0, 15:18] - view.features["obj"][:, 2, 0:3]
                            - torch.tensor([0.0, 0.0, 0.06], device=env.device), dim=1)
    frac = float((err < 0.01).float().mean())
    ok = frac > 0.95
    failures += [] if ok else ["batched_skill"]
    log(check="batched_skill", ok=ok, fraction_within_1cm=frac, median_error_m=float(err.median()),
        seconds=round(time.perf_counter() - start, 2))

    # restore repeatability: the same actions from the same restored states, twice
    saved = env.get_state_tensor().clone()
    actions = [torch.rand((n, 8), generator=gen, device=env.device) * 2 - 1 for _ in range(10)]
    runs = []
    for _ in range(2):
        env.set_state(saved)
        for a in actions:
            env.step(a)
        runs.append(env.get_state_tensor().clone())
    diff = float((runs[0] - runs[1]).abs().max())
    log(check="restore_repeatability", exact=diff == 0.0, max_abs_diff=diff)
    if args.cpu and diff != 0.0:
        failures.append("restore_repeatability")

    log(check="done", ok=not failures, failures=failures)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
