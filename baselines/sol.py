"""SOL (Scalable Option Learning, Henaff et al. 2025) as adapted in the SLAP paper; our own implementation
from the algorithm's description (no code of the authors' is used).

**Policies.** One network serves ``K + 1`` policies: ``K`` learnable *shortcut options* (one per shortcut in
SLAP's training list, :mod:`slap_bench.baselines.shortcut_data`) and the *controller*. Its input is every
object's features plus a one-hot of the acting policy; its heads are the controller's logits over
``n_skills + K`` choices, a Gaussian low-level action (a learned log-std per policy) and a value.

**Execution.** The controller chooses, at a *virtual* step (no env step):
- a grounded given skill (frozen; :func:`~slap_bench.baselines.hierarchy.run_skill`: until its operator's
  target atoms, at most ``skill_max_steps``; a skill whose preconditions fail is a one-step no-op). Skill
  steps are not learning samples;
- or shortcut option ``k``: at its source abstract state (``option_initiation="source"``; else a one-step
  no-op) it acts until the exact target abstract state, the task's success, the episode's end, or
  ``option_max_steps`` steps; then control returns to the controller.

**Rewards.** Option ``k`` gets SLAP's shortcut reward as intrinsic reward: −1 per step, terminal on its
exact target abstract state. The controller gets the task reward (−1 per env step) summed over each of its
choices (an SMDP step, discounted once). There is no controller penalty. So a failed episode's return is
least negative when its env steps are spread over the most decisions: a controller that has rarely reached
the goal can settle on one-step no-ops (measured on Obstacle 2D: ``scripts/probe_sol_controller.py``).

**Returns and update.** Every policy's GAE(λ) runs along its own chain of steps: the controller's from one
decision to the next; an option's through one call, and on into the next call when the controller picks
the same option again right away (bootstrapping from its own value at a switch, as SOL does), see
:class:`SOLBuffer`. An episode's end ends every chain. Advantages are normalized per policy; the loss is the
PPO clipped surrogate + value MSE − entropy (controller and options with their own coefficients), averaged
over all samples. Training episodes last ``train_episode_factor × max_episode_steps`` env steps (the paper's
2×); evaluation uses the env's limit and acts greedily (arg-max choice, Gaussian mean).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from slap_bench.abstractions.structs import AbstractState, ObjectCentricState
from slap_bench.abstractions.system import System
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
    hold_action,
    seed_everything,
    task_observation,
)
from slap_bench.baselines.hierarchy import feasible_mask, run_skill
from slap_bench.baselines.ppo import mismatch_episodes, observation_dim
from slap_bench.baselines.shortcut_data import shortcut_data
from slap_bench.baselines.torch_ppo import (
    chain_gae,
    clipped_surrogate,
    head,
    minibatches,
    mlp,
    normalize_per_group,
)
from slap_bench.harness.method import RunContext
from slap_bench.io import OMIT_IF_DEFAULT
from slap_bench.planning.planner import Episode
from slap_bench.shortcuts.library import format_atoms, parse_atoms
from slap_bench.shortcuts.mdp import scale_action


@dataclass(frozen=True)
class SOLConfig:
    total_env_steps: int
    n_steps: int = 2048  # learner samples (controller + option steps) per update; whole episodes
    batch_size: int = 256
    n_epochs: int = 10
    learning_rate: float = 3e-4
    gamma: float = 0.995
    gae_lambda: float = 0.98
    clip_range: float = 0.2
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    controller_ent_coef: float = 0.01
    option_ent_coef: float = 0.01
    net_arch: tuple[int, ...] = (64, 64)
    option_max_steps: int = 100
    skill_max_steps: int = 100
    train_episode_factor: int = 2
    max_options: int | None = None  # None: SLAP's max_shortcuts
    option_initiation: str = "source"  # "source": an option runs only at its source abstract state; "anywhere"
    mask_infeasible: bool = False  # True: mask skills without preconditions (and options off their source)
    slap_data: str | None = None  # a SLAP run's shortcuts/ folder to take the shortcut data from
    log_every: int = 10_000
    # no-ops (infeasible skills, options off their source) keep the grip: envs with an absolute gripper command
    noop_keeps_grip: bool = field(default=False, metadata=OMIT_IF_DEFAULT)


@dataclass(frozen=True)
class OptionSpec:
    id: str
    source: AbstractState
    target: AbstractState
    target_mask: np.ndarray

    @property
    def label(self) -> str:
        return f"option[{self.id}]"


# ---- the network ------------------------------------------------------------------------------------
class SOLNetwork(nn.Module):
    """One actor-critic for the controller (policy index ``K``) and the ``K`` options (indices ``0..K-1``)."""

    def __init__(self, obs_dim: int, n_options: int, n_choices: int, act_dim: int, hidden: tuple[int, ...]) -> None:
        super().__init__()
        self.n_policies = n_options + 1
        self.controller = n_options
        self.actor = mlp(obs_dim + self.n_policies, hidden)
        self.logits = head(hidden[-1], n_choices, 0.01)
        self.mean = head(hidden[-1], act_dim, 0.01)
        self.log_std = nn.Parameter(torch.zeros(self.n_policies, act_dim))
        self.critic = mlp(obs_dim + self.n_policies, hidden, 1)

    def forward(self, obs: torch.Tensor, policy: torch.Tensor, mask: torch.Tensor | None = None):
        """(choice distribution, action distribution, value) of each row's own policy."""
        x = torch.cat([obs, nn.functional.one_hot(policy, self.n_policies).float()], dim=-1)
        z = self.actor(x)
        logits = self.logits(z)
        if mask is not None:
            logits = logits.masked_fill(~mask, -1e9)
        choice = torch.distributions.Categorical(logits=logits)
        action = torch.distributions.Normal(self.mean(z), self.log_std[policy].exp())
        return choice, action, self.critic(x).squeeze(-1)

    def evaluate(self, obs: torch.Tensor, policy: torch.Tensor, choice: torch.Tensor, action: torch.Tensor,
                 mask: torch.Tensor | None = None):
        """(log-prob, entropy, value) of stored decisions: the choice for controller rows, the low-level
        action for option rows."""
        cat, normal, value = self(obs, policy, mask)
        is_ctrl = policy == self.controller
        logp = torch.where(is_ctrl, cat.log_prob(choice), normal.log_prob(action).sum(-1))
        entropy = torch.where(is_ctrl, cat.entropy(), normal.entropy().sum(-1))
        return logp, entropy, value


# ---- the rollout buffer and per-policy returns ------------------------------------------------------
class SOLBuffer:
    """Interleaved controller and option steps of whole episodes, with each policy's chain (``next_index``).

    Call :meth:`controller` at each decision, :meth:`controller_result` once its choice has run,
    :meth:`option_step` per option env step, :meth:`end_call` when an option returns control, and
    :meth:`end_episode` at an episode's end.
    """

    FIELDS = ("obs", "policy", "choice", "action", "logp", "value", "reward", "terminal", "next_obs", "mask")

    def __init__(self, n_options: int, obs_dim: int, act_dim: int, n_choices: int) -> None:
        self.controller_index = n_options
        self.obs_dim, self.act_dim, self.n_choices = obs_dim, act_dim, n_choices
        self.data: dict[str, list[Any]] = {k: [] for k in self.FIELDS}
        self.next_index: list[int] = []
        self._last_decision: int | None = None
        self._call_prev: int | None = None  # the previous step of the running option call
        self._pending: tuple[int, int] | None = None  # (option, its last step) of a call cut by the length limit

    def __len__(self) -> int:
        return len(self.next_index)

    def _add(self, **row: Any) -> int:
        for k in self.FIELDS:
            self.data[k].append(row[k])
        self.next_index.append(-1)
        return len(self.next_index) - 1

    def controller(self, obs: np.ndarray, choice: int, logp: float, value: float, option: int | None,
                   mask: np.ndarray | None = None) -> int:
        """A decision; ``option`` is the option index it chose (None for a skill)."""
        i = self._add(obs=obs, policy=self.controller_index, choice=choice, action=np.zeros(self.act_dim, np.float32),
                      logp=logp, value=value, reward=0.0, terminal=False, next_obs=obs,
                      mask=np.ones(self.n_choices, bool) if mask is None else mask)
        if self._last_decision is not None:
            self.next_index[self._last_decision] = i
        self._last_decision = i
        if self._pending is not None and self._pending[0] != option:
            self._pending = None  # another policy acts: that option's chain ends (it bootstraps from its value)
        return i

    def controller_result(self, i: int, reward: float, next_obs: np.ndarray, terminal: bool) -> None:
        self.data["reward"][i] = reward
        self.data["next_obs"][i] = next_obs
        self.data["terminal"][i] = terminal

    def option_step(self, option: int, obs: np.ndarray, action: np.ndarray, logp: float, value: float,
                    reward: float, next_obs: np.ndarray, terminal: bool) -> int:
        i = self._add(obs=obs, policy=option, choice=0, action=action, logp=logp, value=value, reward=reward,
                      terminal=terminal, next_obs=next_obs, mask=np.ones(self.n_choices, bool))
        if self._call_prev is not None:
            self.next_index[self._call_prev] = i
        elif self._pending is not None and self._pending[0] == option:
            self.next_index[self._pending[1]] = i  # the same option picked again right away: one chain
        self._pending = None
        self._call_prev = i
        return i

    def end_call(self, option: int, continuable: bool) -> None:
        """An option call returned; ``continuable``: cut by its length limit (not at its target, episode on)."""
        self._pending = (option, self._call_prev) if continuable and self._call_prev is not None else None
        self._call_prev = None

    def end_episode(self) -> None:
        self._last_decision = None
        self._call_prev = None
        self._pending = None

    def arrays(self) -> dict[str, np.ndarray]:
        out = {k: np.array(v) for k, v in self.data.items()}
        out["next_index"] = np.array(self.next_index, dtype=np.int64)
        return out


def sol_advantages(batch: dict[str, np.ndarray], next_values: np.ndarray, gamma: float, lam: float):
    """Per-policy GAE(λ) along the buffer's chains: (advantages, returns)."""
    return chain_gae(batch["reward"].astype(np.float64), batch["value"].astype(np.float64),
                     np.asarray(next_values, np.float64), batch["terminal"].astype(bool), batch["next_index"], gamma, lam)


def sol_loss(net: SOLNetwork, batch: dict[str, torch.Tensor], cfg: SOLConfig) -> tuple[torch.Tensor, dict[str, float]]:
    """PPO loss of a minibatch: per-policy normalized advantages, clipped surrogate, value MSE, entropy
    bonus with the controller's and the options' coefficients, averaged over all samples."""
    mask = batch["mask"] if cfg.mask_infeasible else None
    logp, entropy, value = net.evaluate(batch["obs"], batch["policy"], batch["choice"], batch["action"], mask)
    adv = normalize_per_group(batch["adv"], batch["policy"])
    pg = clipped_surrogate(logp, batch["logp"], adv, cfg.clip_range)
    vloss = (value - batch["ret"]) ** 2
    is_ctrl = batch["policy"] == net.controller
    coef = torch.where(is_ctrl, torch.tensor(cfg.controller_ent_coef), torch.tensor(cfg.option_ent_coef))
    loss = (pg + cfg.vf_coef * vloss - coef * entropy).mean()
    return loss, {"policy": pg.mean().detach().item(), "value": vloss.mean().detach().item(),
                  "entropy": entropy.mean().detach().item()}


# ---- acting -----------------------------------------------------------------------------------------
StepFn = Callable[[np.ndarray, str, str | None], tuple[ObjectCentricState, bool, bool]]


class SOLAgent:
    """Runs episodes with the controller, the frozen skills and the options (training: sampled, stored in a
    :class:`SOLBuffer`; evaluation: greedy)."""

    def __init__(self, system: System, net: SOLNetwork, options: list[OptionSpec], cfg: SOLConfig) -> None:
        self.system = system
        self.net = net
        self.options = options
        self.cfg = cfg
        self.ops = system.ground_operators
        self.objects = feature_objects(system)
        self.n_skills = len(self.ops)
        self.inference_s = 0.0  # time spent in the network (evaluation reports it as decision time)

    def choice_mask(self, atoms: AbstractState) -> np.ndarray:
        skills = feasible_mask(self.system, atoms)
        opts = np.array([self.cfg.option_initiation != "source" or o.source == atoms for o in self.options], bool)
        mask = np.concatenate([skills, opts])
        return mask if mask.any() else np.ones_like(mask)

    def _act(self, obs: np.ndarray, policy: int, mask: np.ndarray | None, stochastic: bool):
        started = time.perf_counter()
        try:
            return self._infer(obs, policy, mask, stochastic)
        finally:
            self.inference_s += time.perf_counter() - started

    def _infer(self, obs: np.ndarray, policy: int, mask: np.ndarray | None, stochastic: bool):
        with torch.no_grad():
            cat, normal, value = self.net(torch.as_tensor(obs[None]), torch.tensor([policy]),
                                          None if mask is None else torch.as_tensor(mask[None]))
            if policy == self.net.controller:
                choice = cat.sample() if stochastic else cat.probs.argmax(-1)
                return int(choice[0]), float(cat.log_prob(choice)[0]), float(value[0])
            action = normal.sample() if stochastic else normal.mean
            return action[0].numpy(), float(normal.log_prob(action).sum(-1)[0]), float(value[0])

    def run_episode(self, state: ObjectCentricState, step: StepFn, stochastic: bool, buffer: SOLBuffer | None = None,
                    on_call_end: Callable[[bool], None] | None = None) -> tuple[bool, int]:
        """Act until the task is solved or ``step`` reports the episode out of steps: (success, env steps)."""
        system, cfg = self.system, self.cfg
        total = 0
        success = False
        while True:
            obs = task_observation(state, self.objects)
            atoms = system.abstract(state)[0]
            mask = self.choice_mask(atoms) if cfg.mask_infeasible else None
            choice, logp, value = self._act(obs, self.net.controller, mask, stochastic)
            option = choice - self.n_skills if choice >= self.n_skills else None
            ci = buffer.controller(obs, choice, logp, value, option, mask) if buffer is not None else -1
            steps = 0
            if option is None:
                outcome = run_skill(system, self.ops[choice], state, lambda a, label: step(a, label, None),
                                    cfg.skill_max_steps, cfg.noop_keeps_grip)
                state, success, out, steps = outcome.state, outcome.success, outcome.out_of_time, outcome.steps
                reached = outcome.reached
            else:
                spec = self.options[option]
                if cfg.option_initiation == "source" and atoms != spec.source:
                    noop = hold_action(system, state if cfg.noop_keeps_grip else None)
                    state, success, out = step(noop, f"noop[{spec.label}]", None)
                    steps, reached = 1, False
                else:
                    state, success, out, steps, reached = self._run_option(option, state, step, stochastic, buffer)
            total += steps
            if on_call_end is not None:
                on_call_end(reached)
            if buffer is not None:
                buffer.controller_result(ci, -float(steps), task_observation(state, self.objects), success)
            if success or out:
                if buffer is not None:
                    buffer.end_episode()
                return success, total

    def _run_option(self, k: int, state: ObjectCentricState, step: StepFn, stochastic: bool,
                    buffer: SOLBuffer | None):
        spec = self.options[k]
        success = out = reached = False
        steps = 0
        while steps < self.cfg.option_max_steps:
            obs = task_observation(state, self.objects)
            action, logp, value = self._act(obs, k, None, stochastic)
            state, success, out = step(scale_action(self.system, action), spec.label, spec.id)
            steps += 1
            reached = bool(np.array_equal(self.system.atom_masks(state)[0], spec.target_mask))
            if buffer is not None:
                buffer.option_step(k, obs, np.asarray(action, np.float32), logp, value, -1.0,
                                   task_observation(state, self.objects), reached)
            if reached or success or out:
                break
        if buffer is not None:
            buffer.end_call(k, continuable=not (reached or success or out))
        return state, success, out, steps, reached


def option_specs(system: System, shortcuts: list[tuple[str, AbstractState, AbstractState]]) -> list[OptionSpec]:
    return [OptionSpec(sid, src, tgt, system.atom_table.to_mask(tgt)) for sid, src, tgt in shortcuts]


# ---- the method -------------------------------------------------------------------------------------
class SOLBaseline(BaselineMethod):
    name = "sol"
    description = ("SOL (adapted as in the SLAP paper): one PPO network for a controller over the frozen grounded "
                   "skills + learnable shortcut options (SLAP's shortcut data, sparse intrinsic reward)")
    uses_shortcut_data = True

    def fit(self, ctx: RunContext):
        cfg: SOLConfig = self.config(ctx)
        seed_everything(ctx.seed)
        data = shortcut_data(ctx, ctx.preset.slap, cfg.max_options, cfg.slap_data)
        system = ctx.system_factory()
        env = TaskEnv(ctx.system_factory, list(ctx.train_seeds), cfg.train_episode_factor * system.max_episode_steps)
        system = env.system
        options = option_specs(system, [(c.id, c.source, c.target) for c in data.selected])
        n_choices = len(system.ground_operators) + len(options)
        obs_dim, act_dim = observation_dim(system), int(system.action_space.shape[0])
        net = SOLNetwork(obs_dim, len(options), n_choices, act_dim, cfg.net_arch)
        optimizer = torch.optim.Adam(net.parameters(), lr=cfg.learning_rate, eps=1e-5)
        generator = torch.Generator().manual_seed(ctx.seed)
        agent = SOLAgent(system, net, options, cfg)
        limit = system.max_episode_steps
        curves = CurveLogger(ctx.out_dir, cfg.log_every, limit, f"{self.name} ({ctx.env_name})")
        saver = LoopCheckpoint(self.checkpoint(ctx), sb3_utils.CHECKPOINT_EVERY)
        counters = saver.resume(net, optimizer, generator, env, curves) or {
            "episodes": 0, "successes": 0, "updates": 0,
            "option_calls": {o.id: [0, 0] for o in options},  # calls, reached
        }
        episodes, successes, updates = (int(counters[k]) for k in ("episodes", "successes", "updates"))
        option_calls: dict[str, list[int]] = {k: [int(n) for n in v] for k, v in counters["option_calls"].items()}

        def step(action: np.ndarray, label: str, shortcut_id: str | None):
            return env.skill_step(action, label)

        first = True
        while env.env_steps < cfg.total_env_steps:
            buffer = SOLBuffer(len(options), obs_dim, act_dim, n_choices)
            while len(buffer) < cfg.n_steps and env.env_steps < cfg.total_env_steps:
                state = env.reset_state(seed=saver.first_seed(ctx.seed) if first else None)
                first = False
                success, steps = agent.run_episode(state, step, True, buffer)
                episodes += 1
                ok = success and steps <= limit
                successes += ok
                curves.episode(ok, steps)
                curves.steps(env.env_steps)
            self._count_calls(buffer, options, option_calls)
            if len(buffer) > 0:
                self._update(net, optimizer, buffer, cfg, generator)
                updates += 1
            saver.maybe_save(net, optimizer, generator, env, curves,
                             {"episodes": episodes, "successes": successes, "updates": updates,
                              "option_calls": option_calls}, cfg.total_env_steps)
        curves.close(env.env_steps)
        report = {
            "env_steps": {**data.env_steps, "train": int(env.env_steps)},
            "wall_clock_s": dict(data.wall_clock_s),
            **data.counts(),
            "learned": len(options),
            "shortcut_data": data.source, "shortcut_data_sha256": data.data_sha256,
            "train_episodes": episodes, "train_success_rate": successes / episodes if episodes else 0.0,
            "updates": updates, **saver.report(),
            "option_calls": {k: {"calls": v[0], "reached": v[1]} for k, v in option_calls.items()},
        }
        meta = {"obs_dim": obs_dim, "act_dim": act_dim, "skills": [str(op) for op in system.ground_operators],
                "options": [{"id": o.id, "source": format_atoms(o.source), "target": format_atoms(o.target)}
                            for o in options],
                "object_types": {o.name: o.type for o in system.objects}}
        return {"policy.pt": net}, report, meta

    @staticmethod
    def _count_calls(buffer: SOLBuffer, options: list[OptionSpec], counts: dict[str, list[int]]) -> None:
        """Option calls (first steps of chains after a decision) and how many reached their target."""
        if len(buffer) == 0:
            return
        policy = np.array(buffer.data["policy"])
        terminal = np.array(buffer.data["terminal"])
        controller = len(options)
        for i in range(len(buffer)):
            k = int(policy[i])
            if k != controller and (i == 0 or policy[i - 1] == controller):
                counts[options[k].id][0] += 1
            if k != controller and terminal[i]:
                counts[options[k].id][1] += 1

    @staticmethod
    def _update(net: SOLNetwork, optimizer: torch.optim.Optimizer, buffer: SOLBuffer, cfg: SOLConfig,
                generator: torch.Generator) -> None:
        arrays = buffer.arrays()
        obs = torch.as_tensor(arrays["obs"], dtype=torch.float32)
        policy = torch.as_tensor(arrays["policy"], dtype=torch.int64)
        with torch.no_grad():
            _, _, next_values = net(torch.as_tensor(arrays["next_obs"], dtype=torch.float32), policy)
        adv, ret = sol_advantages(arrays, next_values.numpy(), cfg.gamma, cfg.gae_lambda)
        batch = {
            "obs": obs, "policy": policy, "choice": torch.as_tensor(arrays["choice"], dtype=torch.int64),
            "action": torch.as_tensor(arrays["action"], dtype=torch.float32),
            "logp": torch.as_tensor(arrays["logp"], dtype=torch.float32),
            "mask": torch.as_tensor(arrays["mask"], dtype=torch.bool),
            "adv": torch.as_tensor(adv, dtype=torch.float32), "ret": torch.as_tensor(ret, dtype=torch.float32),
        }
        for _ in range(cfg.n_epochs):
            for idx in minibatches(len(obs), cfg.batch_size, generator):
                loss, _ = sol_loss(net, {k: v[idx] for k, v in batch.items()}, cfg)
                optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(net.parameters(), cfg.max_grad_norm)
                optimizer.step()

    def rollout(self, ctx: RunContext, store: ModelStore, task_seeds: list[int], video_dir: Path | None,
                num_videos: int) -> list[Episode]:
        cfg: SOLConfig = self.config(ctx)
        meta = store.manifest["meta"]
        system = ctx.eval_system()
        if observation_dim(system) != meta["obs_dim"] or [str(o) for o in system.ground_operators] != meta["skills"]:
            return mismatch_episodes(task_seeds, system.max_episode_steps,
                                     "the eval env's objects (observation or grounded skills) differ from training")
        types = meta["object_types"]
        options = option_specs(system, [(o["id"], parse_atoms(o["source"], types), parse_atoms(o["target"], types))
                                        for o in meta["options"]])
        net = SOLNetwork(meta["obs_dim"], len(options), len(meta["skills"]) + len(options), meta["act_dim"],
                         cfg.net_arch)
        net.load_state_dict(store.load_state("policy.pt"))
        net.eval()
        agent = SOLAgent(system, net, options, cfg)

        def run(runner: EpisodeRunner) -> None:
            def step(action: np.ndarray, label: str, shortcut_id: str | None):
                state = runner.step(action, label, shortcut_id is not None, shortcut_id)
                return state, runner.success, runner.done

            if runner.done:
                return
            before = agent.inference_s
            agent.run_episode(runner.state, step, stochastic=False, on_call_end=runner.end_segment)
            runner.decision_time_s += agent.inference_s - before

        return evaluate_episodes(system, task_seeds, self.name, run, video_dir, num_videos, ctx.on_episode)
