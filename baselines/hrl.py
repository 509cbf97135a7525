"""Hierarchical RL over the given skills: the paper's version (``hrl``) and a MAPLE-like masked one
(``hrl_masked``).

``hrl`` (SB3 PPO, as in the paper and the authors' ``HierarchicalWrapper``): the action is the low-level
action (``[-1, 1]^d``) followed by one activation in ``[0, 1]`` per grounded skill
(``system.ground_operators``, the full typed product; with ``HRLConfig.skills = "static"`` only the
groundings whose static preconditions can hold, :func:`~slap_bench.baselines.hierarchy.statically_possible`).
If the largest activation exceeds 0.5 the arg-max
skill runs to completion (:func:`~slap_bench.baselines.hierarchy.run_skill`: until its operator's target
atoms, at most ``skill_max_steps`` steps; a skill whose preconditions fail is a one-step no-op), else the
low-level action is applied for one step. Reward −1 per env step the decision took; the episode ends at
the goal or after ``max_episode_steps`` env steps. Unlike the reference, evaluation decodes the same way
(the reference passed the augmented action to the env and crashed) and counts every env step.

``hrl_masked`` (our own PPO loop, :mod:`slap_bench.baselines.torch_ppo`): a categorical choice among
"low-level action" and the grounded skills whose preconditions hold (the others are masked out, the
analogue of MAPLE's affordances), plus a Gaussian low-level action used when "low-level action" is chosen.
The decision's log-probability is that of the choice, plus the Gaussian's for low-level actions.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from slap_bench.abstractions.structs import ObjectCentricState
from slap_bench.baselines import sb3_utils
from slap_bench.baselines.base import BaselineMethod
from slap_bench.baselines.common import (
    CurveLogger,
    EpisodeRunner,
    LoopCheckpoint,
    ModelStore,
    TaskEnv,
    evaluate_episodes,
    feature_objects,
    seed_everything,
    task_observation,
)
from slap_bench.baselines.hierarchy import decode_hrl_action, feasible_mask, run_skill, statically_possible
from slap_bench.baselines.ppo import load_actor_critic, mismatch_episodes, observation_dim
from slap_bench.baselines.sb3_utils import (
    SB3PPOConfig,
    gaussian_mean,
    make_vec_env,
    ppo_model,
    train,
    train_summary,
)
from slap_bench.baselines.torch_ppo import (
    chain_gae,
    clipped_surrogate,
    flat_next_index,
    head,
    minibatches,
    mlp,
)
from slap_bench.harness.method import RunContext
from slap_bench.io import OMIT_IF_DEFAULT
from slap_bench.planning.planner import Episode
from slap_bench.shortcuts.mdp import scale_action


def eval_step_fn(runner: EpisodeRunner):
    """The ``StepFn`` of :func:`run_skill` in an evaluation episode."""

    def step(action: np.ndarray, label: str) -> tuple[ObjectCentricState, bool, bool]:
        state = runner.step(action, label)
        return state, runner.success, runner.done

    return step


# ---- hrl: the paper's version -----------------------------------------------------------------------
HRL_SKILL_SETS = ("all", "static")
# "unit": activations in [0, 1], as first built. SB3 clips sampled actions to the box, so saturated
# activations tie at 1.0 and the arg-max then picks by grounding order, not by the policy (docs/baselines.md).
# "unbounded": the activations reach the decode unclipped (bounded by float32's largest value, as SB3 needs
# finite bounds); the 0.5 threshold and the arg-max are unchanged.
HRL_ACTIVATION_BOXES = ("unit", "unbounded")


@dataclass(frozen=True)
class HRLConfig:
    ppo: SB3PPOConfig
    skill_max_steps: int = 50
    threshold: float = 0.5
    train_episode_steps: int | None = None
    # an infeasible skill's no-op keeps the grip (envs with an absolute gripper command; hierarchy.run_skill)
    noop_keeps_grip: bool = field(default=False, metadata=OMIT_IF_DEFAULT)
    # which grounded skills get an activation: "all" (the paper's full typed product) or "static" (those
    # whose static preconditions can hold; for domains whose full product is too large for PPO, see presets)
    skills: str = field(default="all", metadata=OMIT_IF_DEFAULT)
    activations: str = field(default="unit", metadata=OMIT_IF_DEFAULT)  # HRL_ACTIVATION_BOXES

    def __post_init__(self) -> None:
        if self.skills not in HRL_SKILL_SETS:
            raise ValueError(f"HRLConfig.skills must be one of {HRL_SKILL_SETS}, got {self.skills!r}")
        if self.activations not in HRL_ACTIVATION_BOXES:
            raise ValueError(f"HRLConfig.activations must be one of {HRL_ACTIVATION_BOXES}, got {self.activations!r}")


class HRLEnv(TaskEnv):
    """The full task with the paper's augmented action (see the module docstring)."""

    def __init__(self, system_factory: Any, task_seeds: list[int], skill_max_steps: int, threshold: float = 0.5,
                 max_steps: int | None = None, noop_keeps_grip: bool = False, skills: str = "all",
                 activations: str = "unit"):
        super().__init__(system_factory, task_seeds, max_steps)
        self.noop_keeps_grip = noop_keeps_grip
        self.ops = hrl_skills(self.system, skills, self.task_seeds[0], self.env)
        self.low_dim = self.system.action_space.shape[0]
        self.skill_max_steps = skill_max_steps
        self.threshold = threshold
        self.action_space = hrl_action_space(self.low_dim, len(self.ops), activations)
        self.state: ObjectCentricState | None = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        gym.Env.reset(self, seed=seed)
        self.state = self._reset_task(options)
        return task_observation(self.state, self.objects), {}

    def step(self, action: np.ndarray):
        assert self.state is not None
        before = self._t
        kind, arg = decode_hrl_action(action, self.low_dim, self.threshold)
        if kind == "skill":
            outcome = run_skill(self.system, self.ops[int(arg)], self.state, self.skill_step, self.skill_max_steps,
                                self.noop_keeps_grip)
            self.state, success = outcome.state, outcome.success
        else:
            self.state, success = self.step_env(scale_action(self.system, np.asarray(arg)))
        steps = self._t - before
        truncated = self.out_of_time and not success
        info = {"is_success": success, "env_steps": steps, "episode_env_steps": self._t}
        return task_observation(self.state, self.objects), -float(steps), success, truncated, info


def hrl_skills(system: Any, skills: str, task_seed: int, env: Any = None) -> tuple:
    """The grounded skills that get an activation (``HRLConfig.skills``). "static" reads the static atoms
    from task ``task_seed`` (the same in every task of an env: which objects are movable, which is the
    target), in ``env`` or, if None, in an env of its own."""
    if skills == "all":
        return system.ground_operators
    if skills != "static":
        raise ValueError(f"skills must be one of {HRL_SKILL_SETS}, got {skills!r}")
    own = env is None
    env = system.make_env(1) if own else env
    try:
        system.reset(env, task_seed)
        return statically_possible(system, system.abstract_state(env))
    finally:
        if own:
            env.close()


def hrl_action_space(low_dim: int, n_skills: int, activations: str = "unit") -> gym.spaces.Box:
    """``[low-level action in [-1, 1] (low_dim), one activation per skill (n_skills)]``; the activations'
    bounds per ``HRL_ACTIVATION_BOXES``."""
    if activations not in HRL_ACTIVATION_BOXES:
        raise ValueError(f"activations must be one of {HRL_ACTIVATION_BOXES}, got {activations!r}")
    big = float(np.finfo(np.float32).max)  # SB3 requires finite bounds; no Gaussian sample comes near this
    lo, hi = (0.0, 1.0) if activations == "unit" else (-big, big)
    low = np.concatenate([-np.ones(low_dim), np.full(n_skills, lo)])
    high = np.concatenate([np.ones(low_dim), np.full(n_skills, hi)])
    return gym.spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)


class HRLBaseline(BaselineMethod):
    name = "hrl"
    description = ("Hierarchical RL (paper): SB3 PPO outputs a low-level action + one activation per grounded skill; "
                   "max activation > 0.5 runs that skill to completion")

    def fit(self, ctx: RunContext):
        cfg: HRLConfig = self.config(ctx)
        seed_everything(ctx.seed)
        system = ctx.system_factory()
        make = functools.partial(HRLEnv, ctx.system_factory, list(ctx.train_seeds), cfg.skill_max_steps,
                                 cfg.threshold, cfg.train_episode_steps, cfg.noop_keeps_grip, cfg.skills,
                                 cfg.activations)
        skills = hrl_skills(system, cfg.skills, ctx.train_seeds[0])  # what every env of the vector uses
        vec = make_vec_env([make] * cfg.ppo.n_envs)
        curves = CurveLogger(ctx.out_dir, cfg.ppo.log_every, system.max_episode_steps, f"{self.name} ({ctx.env_name})")
        model, monitor = train(vec, lambda v: ppo_model(v, cfg.ppo, ctx.seed), cfg.ppo.total_env_steps, curves,
                               self.checkpoint(ctx))
        report = train_summary(monitor, curves)
        meta = {"obs_dim": observation_dim(system), "low_dim": int(system.action_space.shape[0]),
                "skills": [str(op) for op in skills]}
        return {"policy.pt": model.policy}, report, meta

    def rollout(self, ctx: RunContext, store: ModelStore, task_seeds: list[int], video_dir: Path | None,
                num_videos: int) -> list[Episode]:
        cfg: HRLConfig = self.config(ctx)
        meta = store.manifest["meta"]
        system = ctx.eval_system()
        by_name = {str(op): op for op in system.ground_operators}
        if observation_dim(system) != meta["obs_dim"] or any(s not in by_name for s in meta["skills"]) or (
                cfg.skills == "all" and list(by_name) != meta["skills"]):
            return mismatch_episodes(task_seeds, system.max_episode_steps,
                                     "the eval env's objects (observation or grounded skills) differ from training")
        ops = [by_name[s] for s in meta["skills"]]  # the policy's activations, in training's order
        low_dim = meta["low_dim"]
        policy = load_actor_critic(store, "policy.pt", meta["obs_dim"], low_dim + len(ops), cfg.ppo.net_arch)
        space = hrl_action_space(low_dim, len(ops), cfg.activations)
        objects = feature_objects(system)

        def run(runner: EpisodeRunner) -> None:
            step = eval_step_fn(runner)
            while not runner.done:
                started = time.perf_counter()
                action = np.clip(gaussian_mean(policy, task_observation(runner.state, objects)), space.low, space.high)
                kind, arg = decode_hrl_action(action, low_dim, cfg.threshold)
                runner.decision_time_s += time.perf_counter() - started
                if kind == "skill":
                    outcome = run_skill(system, ops[int(arg)], runner.state, step, cfg.skill_max_steps,
                                        cfg.noop_keeps_grip)
                    runner.end_segment(outcome.reached)
                else:
                    runner.step(scale_action(system, np.asarray(arg)), "low-level")

        return evaluate_episodes(system, task_seeds, self.name, run, video_dir, num_videos, ctx.on_episode)


# ---- hrl_masked: MAPLE-like -------------------------------------------------------------------------
@dataclass(frozen=True)
class MaskedPPOConfig:
    """Our PPO for hybrid actions; ``n_steps`` decisions per rollout."""

    total_env_steps: int
    n_steps: int = 512
    batch_size: int = 64
    n_epochs: int = 10
    learning_rate: float = 3e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.05
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    net_arch: tuple[int, ...] = (64, 64)
    log_every: int = 10_000


@dataclass(frozen=True)
class HRLMaskedConfig:
    ppo: MaskedPPOConfig
    skill_max_steps: int = 50
    train_episode_steps: int | None = None
    noop_keeps_grip: bool = field(default=False, metadata=OMIT_IF_DEFAULT)  # as HRLConfig's


LOW_LEVEL = 0  # choice index of "apply the low-level action"; skill j is choice j + 1


class HybridActorCritic(nn.Module):
    """Masked categorical over {low-level action, skills} + Gaussian low-level action + value."""

    def __init__(self, obs_dim: int, n_skills: int, act_dim: int, hidden: tuple[int, ...]) -> None:
        super().__init__()
        self.trunk = mlp(obs_dim, hidden)
        self.logits = head(hidden[-1], n_skills + 1, 0.01)
        self.mean = head(hidden[-1], act_dim, 0.01)
        self.log_std = nn.Parameter(torch.zeros(act_dim))
        self.value = mlp(obs_dim, hidden, 1)

    def forward(self, obs: torch.Tensor, mask: torch.Tensor):
        z = self.trunk(obs)
        logits = self.logits(z).masked_fill(~mask, -1e9)
        choice = torch.distributions.Categorical(logits=logits)
        low = torch.distributions.Normal(self.mean(z), self.log_std.exp().expand(obs.shape[0], -1))
        return choice, low, self.value(obs).squeeze(-1)

    def evaluate(self, obs: torch.Tensor, mask: torch.Tensor, choice: torch.Tensor, low: torch.Tensor):
        """(log-prob of each decision, entropy, value)."""
        cat, normal, value = self(obs, mask)
        logp = cat.log_prob(choice) + (choice == LOW_LEVEL).float() * normal.log_prob(low).sum(-1)
        entropy = cat.entropy() + normal.entropy().sum(-1)
        return logp, entropy, value


def decision_mask(system: Any, state: ObjectCentricState) -> np.ndarray:
    """``(1 + n_skills,)``: the low-level action is always allowed, skills only where their preconditions hold."""
    return np.concatenate([[True], feasible_mask(system, system.abstract(state)[0])])


class HRLMaskedBaseline(BaselineMethod):
    name = "hrl_masked"
    description = ("MAPLE-like hierarchical RL: PPO over a masked choice among the applicable grounded skills and "
                   "a low-level action (Gaussian)")

    def fit(self, ctx: RunContext):
        cfg: HRLMaskedConfig = self.config(ctx)
        p = cfg.ppo
        seed_everything(ctx.seed)
        env = TaskEnv(ctx.system_factory, list(ctx.train_seeds), cfg.train_episode_steps)
        system = env.system
        ops = system.ground_operators
        act_dim = system.action_space.shape[0]
        net = HybridActorCritic(observation_dim(system), len(ops), act_dim, p.net_arch)
        optimizer = torch.optim.Adam(net.parameters(), lr=p.learning_rate, eps=1e-5)
        generator = torch.Generator().manual_seed(ctx.seed)
        curves = CurveLogger(ctx.out_dir, p.log_every, system.max_episode_steps, f"{self.name} ({ctx.env_name})")
        saver = LoopCheckpoint(self.checkpoint(ctx), sb3_utils.CHECKPOINT_EVERY)
        counters = saver.resume(net, optimizer, generator, env, curves) or {"episodes": 0, "successes": 0}
        episodes, successes = int(counters["episodes"]), int(counters["successes"])
        state = env.reset_state(seed=saver.first_seed(ctx.seed))
        while env.env_steps < p.total_env_steps:
            buf: dict[str, list[Any]] = {k: [] for k in ("obs", "mask", "choice", "low", "logp", "value", "reward",
                                                         "terminal", "done", "next_obs", "next_mask")}
            while len(buf["obs"]) < p.n_steps and env.env_steps < p.total_env_steps:
                obs = task_observation(state, env.objects)
                mask = decision_mask(system, state)
                with torch.no_grad():
                    cat, normal, value = net(torch.as_tensor(obs[None]), torch.as_tensor(mask[None]))
                    choice = cat.sample()
                    low = normal.sample()
                    logp = cat.log_prob(choice) + (choice == LOW_LEVEL).float() * normal.log_prob(low).sum(-1)
                before = env.env_steps
                c = int(choice[0])
                if c == LOW_LEVEL:
                    state, success = env.step_env(scale_action(system, low[0].numpy()))
                else:
                    outcome = run_skill(system, ops[c - 1], state, env.skill_step, cfg.skill_max_steps,
                                        cfg.noop_keeps_grip)
                    state, success = outcome.state, outcome.success
                done = success or env.out_of_time
                for k, v in (("obs", obs), ("mask", mask), ("choice", c), ("low", low[0].numpy()),
                             ("logp", float(logp[0])), ("value", float(value[0])),
                             ("reward", -float(env.env_steps - before)), ("terminal", success), ("done", done),
                             ("next_obs", task_observation(state, env.objects)), ("next_mask", decision_mask(system, state))):
                    buf[k].append(v)
                curves.steps(env.env_steps)
                if done:
                    episodes += 1
                    successes += success
                    curves.episode(success, env._t)
                    state = env.reset_state()
            self._update(net, optimizer, buf, p, generator)
            saver.maybe_save(net, optimizer, generator, env, curves, {"episodes": episodes, "successes": successes},
                             p.total_env_steps)
        curves.close(env.env_steps)
        report = {"env_steps": {"train": int(env.env_steps)}, "train_episodes": episodes,
                  "train_success_rate": successes / episodes if episodes else 0.0, **saver.report()}
        meta = {"obs_dim": observation_dim(system), "act_dim": int(act_dim), "skills": [str(op) for op in ops]}
        return {"policy.pt": net}, report, meta

    @staticmethod
    def _update(net: HybridActorCritic, optimizer: torch.optim.Optimizer, buf: dict[str, list[Any]],
                p: MaskedPPOConfig, generator: torch.Generator) -> None:
        obs = torch.as_tensor(np.array(buf["obs"]))
        mask = torch.as_tensor(np.array(buf["mask"]))
        choice = torch.as_tensor(np.array(buf["choice"]), dtype=torch.int64)
        low = torch.as_tensor(np.array(buf["low"]))
        old_logp = torch.as_tensor(np.array(buf["logp"]), dtype=torch.float32)
        with torch.no_grad():
            _, _, next_values = net(torch.as_tensor(np.array(buf["next_obs"])), torch.as_tensor(np.array(buf["next_mask"])))
        adv, ret = chain_gae(np.array(buf["reward"]), np.array(buf["value"]), next_values.numpy().astype(np.float64),
                             np.array(buf["terminal"]), flat_next_index(np.array(buf["done"])), p.gamma, p.gae_lambda)
        adv_t = torch.as_tensor(adv, dtype=torch.float32)
        ret_t = torch.as_tensor(ret, dtype=torch.float32)
        for _ in range(p.n_epochs):
            for idx in minibatches(len(obs), p.batch_size, generator):
                logp, entropy, value = net.evaluate(obs[idx], mask[idx], choice[idx], low[idx])
                a = adv_t[idx]
                if len(idx) > 1:
                    a = (a - a.mean()) / (a.std() + 1e-8)
                loss = (clipped_surrogate(logp, old_logp[idx], a, p.clip_range).mean()
                        + p.vf_coef * ((value - ret_t[idx]) ** 2).mean() - p.ent_coef * entropy.mean())
                optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(net.parameters(), p.max_grad_norm)
                optimizer.step()

    def rollout(self, ctx: RunContext, store: ModelStore, task_seeds: list[int], video_dir: Path | None,
                num_videos: int) -> list[Episode]:
        cfg: HRLMaskedConfig = self.config(ctx)
        meta = store.manifest["meta"]
        system = ctx.eval_system()
        ops = system.ground_operators
        if observation_dim(system) != meta["obs_dim"] or [str(o) for o in ops] != meta["skills"]:
            return mismatch_episodes(task_seeds, system.max_episode_steps,
                                     "the eval env's objects (observation or grounded skills) differ from training")
        net = HybridActorCritic(meta["obs_dim"], len(ops), meta["act_dim"], cfg.ppo.net_arch)
        net.load_state_dict(store.load_state("policy.pt"))
        net.eval()
        objects = feature_objects(system)

        def run(runner: EpisodeRunner) -> None:
            step = eval_step_fn(runner)
            while not runner.done:
                started = time.perf_counter()
                with torch.no_grad():
                    cat, normal, _ = net(torch.as_tensor(task_observation(runner.state, objects)[None]),
                                         torch.as_tensor(decision_mask(system, runner.state)[None]))
                c = int(cat.probs.argmax(-1)[0])
                runner.decision_time_s += time.perf_counter() - started
                if c == LOW_LEVEL:
                    runner.step(scale_action(system, normal.mean[0].numpy()), "low-level")
                else:
                    outcome = run_skill(system, ops[c - 1], runner.state, step, cfg.skill_max_steps,
                                        cfg.noop_keeps_grip)
                    runner.end_segment(outcome.reached)

        return evaluate_episodes(system, task_seeds, self.name, run, video_dir, num_videos, ctx.on_episode)
