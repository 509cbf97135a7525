"""Presets of the learning baselines, per method and env: ``smoke`` (CI-sized), ``default`` (what fits a
few hours on a 2-core CPU) and ``paper`` (the paper's values, appendix "Baselines Details").

A :class:`BaselinePreset` is a harness :class:`~slap_bench.harness.presets.Preset` (so ``run.py`` and the
results files treat it like SLAP's) plus the method's own config. Its ``slap`` field is SLAP's preset of the
same name: the planner, the shortcut data (candidates, pruning) and the shortcut horizon that the
planner-based baselines (Abstract Subgoals, Abstract HER) and SOL share with SLAP.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from slap_bench.harness.presets import PRESETS, Preset
from slap_bench.io import plain


@dataclass(frozen=True)
class BaselinePreset(Preset):
    method: str = ""
    config: Any = None
    uses_shortcut_data: bool = False

    def unavailable(self) -> str | None:
        """Why this preset cannot run on this machine (a GPU preset without a GPU), or None."""
        from slap_bench.baselines.vec_env import backend_unavailable

        algorithm = getattr(self.config, "ppo", None) or getattr(self.config, "sac", None)
        return backend_unavailable(getattr(algorithm, "sim_backend", None))

    def record(self) -> dict[str, Any]:
        """What the results file records as the method's config (verbatim)."""
        out: dict[str, Any] = {"num_train_tasks": self.num_train_tasks, "method": self.method,
                               "baseline": plain(self.config)}
        if self.uses_shortcut_data:
            slap = plain(self.slap)
            out["slap"] = {k: slap[k] for k in ("planner", "pruning", "shortcut_horizon", "max_shortcuts",
                                                  "train_useless", "substitution", "shortcut_attempts")}
        return out


def _obstacle2d() -> dict[str, dict[str, BaselinePreset]]:
    from slap_bench.baselines.abstract_goals import AbstractHERConfig, AbstractSubgoalsConfig
    from slap_bench.baselines.hrl import HRLConfig, HRLMaskedConfig, MaskedPPOConfig
    from slap_bench.baselines.ppo import PPOBaselineConfig
    from slap_bench.baselines.sac_her import SACHERConfig
    from slap_bench.baselines.sb3_utils import SB3PPOConfig, SB3SACConfig
    from slap_bench.baselines.sol import SOLConfig

    slap = PRESETS["obstacle2d"]

    def preset(method: str, name: str, description: str, config: Any, num_train_tasks: int,
               shortcut_data: bool = False) -> BaselinePreset:
        return BaselinePreset(name, description, slap[name if name in slap else "paper"].slap, num_train_tasks,
                              method, config, shortcut_data)

    out: dict[str, dict[str, BaselinePreset]] = {}
    out["ppo"] = {
        "smoke": preset("ppo", "smoke", "CI-sized: 3k env steps, 1 env (DummyVecEnv), rollout 100, batch 50, 2 epochs",
                        PPOBaselineConfig(SB3PPOConfig(3_000, n_envs=1, n_steps=100, batch_size=50, n_epochs=2,
                                                       log_every=1_000)), 2),
        "default": preset("ppo", "default", "2e5 env steps (~15 min here), 2 envs (SubprocVecEnv), paper PPO settings "
                          "otherwise", PPOBaselineConfig(SB3PPOConfig(200_000, n_envs=2)), 100),
        "paper": preset("ppo", "paper", "Paper values: 1e6 env steps, batch 16, lr 3e-4, 10 epochs, gamma 0.99, entropy 0.05, "
                        "64-64 tanh, rollout = episode length (100) x 4 envs (SubprocVecEnv), trained on the 100 train-split "
                        "tasks. Measured ~280 env steps/s (1 env, loaded 2-core CPU): 1e6 fits here (~1 h)", PPOBaselineConfig(SB3PPOConfig(1_000_000, n_envs=4)), 100),
        "paper_batched": preset("ppo", "paper_batched", "The paper preset with its 4 envs in one batched simulator "
                                "(vec_env 'batched', one process) instead of 4 processes: the same transitions and "
                                "updates (tests/test_vec_env.py), 1.7x the env steps/s here (scripts/bench_vec_env.py)",
                                PPOBaselineConfig(SB3PPOConfig(1_000_000, n_envs=4, vec_env="batched")), 100),
    }
    out["sac_her"] = {
        "smoke": preset("sac_her", "smoke", "CI-sized: 1k env steps, 200 random steps first, buffer 10k, batch 32",
                        SACHERConfig(SB3SACConfig(1_000, buffer_size=10_000, batch_size=32, learning_starts=200,
                                                  log_every=500)), 2),
        "default": preset("sac_her", "default", "2e5 env steps (~45 min here), 10k random steps first, paper SAC+HER "
                          "settings otherwise", SACHERConfig(SB3SACConfig(200_000, learning_starts=10_000)), 100),
        "paper": preset("sac_her", "paper", "Paper values: 1e6 env steps, lr 3e-4, buffer 1e6, batch 16, tau 0.005, "
                        "256-256, HER future with 4 sampled goals (ratio 0.8), exploration phase 1000 episodes "
                        "(1e5 random steps; the reference code uses 1000 steps), goal radius 0.01, 100 train-split tasks. "
                        "1e6 took 2.0-2.3 h of training per seed here (one seed per core, 119-139 env steps/s)",
                        SACHERConfig(SB3SACConfig(1_000_000, learning_starts=100_000)), 100),
    }
    out["hrl"] = {
        "smoke": preset("hrl", "smoke", "CI-sized: 3k env steps, 1 env, rollout 64 decisions, batch 32, 2 epochs, skills <= 50 steps"
                        + HRL_ACTIVATIONS_NOTE, HRLConfig(SB3PPOConfig(3_000, n_envs=1, n_steps=64, batch_size=32, n_epochs=2,
                                                                       log_every=1_000), activations=HRL_ACTIVATIONS), 2),
        "default": preset("hrl", "default", "2e5 env steps, 2 envs (SubprocVecEnv), paper PPO settings otherwise, skills <= 50 steps"
                          + HRL_ACTIVATIONS_NOTE, HRLConfig(SB3PPOConfig(200_000, n_envs=2), activations=HRL_ACTIVATIONS), 100),
        "paper": preset("hrl", "paper", "Paper values: 1e6 env steps, PPO batch 16, lr 3e-4, 10 epochs, gamma 0.99, entropy 0.05, "
                        "64-64 tanh, rollout 100 decisions x 4 envs (SubprocVecEnv), activation threshold 0.5, skills run "
                        "<= 50 steps (the planner's T_eval; the reference caps 2-D skills at 20), 100 train-split tasks. "
                        "Measured ~265 env steps/s (1 env): 1e6 fits here (~1 h)" + HRL_ACTIVATIONS_NOTE,
                        HRLConfig(SB3PPOConfig(1_000_000, n_envs=4), activations=HRL_ACTIVATIONS), 100),
    }
    out["hrl_masked"] = {
        "smoke": preset("hrl_masked", "smoke", "CI-sized: 3k env steps, rollout 128 decisions, batch 64, 2 epochs",
                        HRLMaskedConfig(MaskedPPOConfig(3_000, n_steps=128, batch_size=64, n_epochs=2, log_every=1_000)), 2),
        "default": preset("hrl_masked", "default", "2e5 env steps, rollout 512 decisions, batch 64, entropy 0.05",
                          HRLMaskedConfig(MaskedPPOConfig(200_000)), 100),
        "paper": preset("hrl_masked", "paper", "HRL's paper budget and PPO values (1e6 env steps, batch 16, lr 3e-4, 10 epochs, "
                        "gamma 0.99, entropy 0.05, 64-64 tanh), rollout 512 decisions, skills <= 50 steps. Measured ~600 env "
                        "steps/s: 1e6 takes ~30 min here",
                        HRLMaskedConfig(MaskedPPOConfig(1_000_000, batch_size=16)), 100),
    }
    out["sol"] = {
        "smoke": preset("sol", "smoke", "CI-sized: SLAP smoke shortcut data (2 tasks), 3 options, 3k env steps, 256 samples "
                        "per update, batch 64, 2 epochs", SOLConfig(3_000, n_steps=256, batch_size=64, n_epochs=2,
                                                                    max_options=3, log_every=1_000),
                        slap["smoke"].num_train_tasks, shortcut_data=True),
        "default": preset("sol", "default", "SLAP default shortcut data (40 tasks), 2e6 env steps (18 min of training "
                          "here), paper SOL settings otherwise", SOLConfig(2_000_000), slap["default"].num_train_tasks,
                          shortcut_data=True),
        "paper": preset("sol", "paper", "Paper values: 5e7 env steps (does not fit a session here: ~7.5 h per seed; "
                        "paper_1e7 is the largest budget that does), PPO lr 3e-4, "
                        "gamma 0.995, GAE 0.98, controller entropy 0.01, skills and options <= 100 steps, training "
                        "episodes 2x the env limit, no controller penalty, SLAP paper shortcut data (10 tasks)",
                        SOLConfig(50_000_000), slap["paper"].num_train_tasks, shortcut_data=True),
        "paper_1e7": preset("sol", "paper_1e7", "The paper preset with 1e7 env steps instead of 5e7: the largest budget "
                            "whose seed fits one 3 h session here beside another run (a session need not get the "
                            "machine back, so a run must end within one; the default run's 2e6 steps took 1,088 s, "
                            "~1,840 env steps/s, so 1e7 takes ~2 h per seed, 2e7 more than a session)",
                            SOLConfig(10_000_000), slap["paper"].num_train_tasks, shortcut_data=True),
    }
    out["abstract_subgoals"] = {
        "smoke": preset("abstract_subgoals", "smoke", "CI-sized: SLAP smoke shortcut data, 3 shortcuts x 1k PPO steps, 1 env, "
                        "rollout 128, batch 64, 2 epochs, entropy 0.01",
                        AbstractSubgoalsConfig(SB3PPOConfig(3_000, n_steps=128, batch_size=64, n_epochs=2, ent_coef=0.01,
                                                            log_every=1_000), steps_per_shortcut=1_000, max_shortcuts=3),
                        slap["smoke"].num_train_tasks, shortcut_data=True),
        "default": preset("abstract_subgoals", "default", "SLAP default shortcut data and PPO (rollout 64 x 2 envs, batch 64, "
                          "entropy 0.01), 100k steps per shortcut, 500k in all (SLAP default's budget)",
                          AbstractSubgoalsConfig(SB3PPOConfig(500_000, n_envs=2, n_steps=64, batch_size=64, ent_coef=0.01),
                                                 steps_per_shortcut=100_000), slap["default"].num_train_tasks,
                          shortcut_data=True),
        "paper": preset("abstract_subgoals", "paper", "Paper values (SLAP's PPO): 10 tasks' shortcut data, 50k steps per "
                        "shortcut (1000 episodes x 50), batch 16, lr 3e-4, entropy 0.01, 1 env, rollout 50. Measured ~170 env "
                        "steps/s; Obstacle 2D has <= 25 candidates, so <= 1.25e6 steps, <= 2 h here",
                        AbstractSubgoalsConfig(SB3PPOConfig(10**9, n_steps=50, batch_size=16, ent_coef=0.01),
                                               steps_per_shortcut=50_000), slap["paper"].num_train_tasks,
                        shortcut_data=True),
    }
    out["abstract_her"] = {
        "smoke": preset("abstract_her", "smoke", "CI-sized: SLAP smoke shortcut data, 3 shortcuts x 300 SAC steps, buffer "
                        "1000, 19 relabelled goals per real one (ratio 0.95), batch 32, 100 random steps first",
                        AbstractHERConfig(SB3SACConfig(1_000, buffer_size=1_000, batch_size=32, learning_starts=100,
                                                       n_sampled_goal=19, log_every=300), steps_per_shortcut=300,
                                          max_shortcuts=3), slap["smoke"].num_train_tasks, shortcut_data=True),
        "default": preset("abstract_her", "default", "SLAP default shortcut data, 100k steps per shortcut, 500k in all, "
                          "paper Abstract HER settings otherwise",
                          AbstractHERConfig(SB3SACConfig(500_000, buffer_size=1_000, learning_starts=100, n_sampled_goal=19),
                                            steps_per_shortcut=100_000), slap["default"].num_train_tasks,
                          shortcut_data=True),
        "paper": preset("abstract_her", "paper", "Paper values: SAC+HER's (lr 3e-4, batch 16, tau 0.005, 256-256) with buffer "
                        "1000 and relabelling ratio 0.95 (19 goals), 2 x 50 random steps first (reference), 50k steps per "
                        "shortcut (as SLAP), 10 tasks' shortcut data. Measured ~77 env steps/s; <= 25 shortcuts x 50k "
                        "= 1.25e6 steps, <= 4.5 h here",
                        AbstractHERConfig(SB3SACConfig(10**9, buffer_size=1_000, learning_starts=100, n_sampled_goal=19),
                                          steps_per_shortcut=50_000), slap["paper"].num_train_tasks, shortcut_data=True),
    }
    return out


# Training env steps per second from each method's smoke run (curves.csv: env steps / wall clock, 1 env, this
# 2-core CPU shared with 3-6 other jobs), quoted in the descriptions of the presets of these envs. SAC+HER's
# own smoke run was starved (nice 10 next to a nice-0 job), so it quotes Abstract HER's SAC + HER rate.
MEASURED_STEPS_PER_S: dict[str, dict[str, tuple[float, str]]] = {
    "obstacle_tower": {"ppo": (99, "ppo"), "sac_her": (37, "abstract_her"), "hrl": (98, "hrl"),
                       "hrl_masked": (95, "hrl_masked"), "sol": (81, "sol"),
                       "abstract_subgoals": (200, "abstract_subgoals"), "abstract_her": (37, "abstract_her")},
}


# Hierarchical RL's skill activations per env (HRLConfig.skills). The paper's HRL has one per grounded skill of
# the full typed product; the Drawer's 10 operators with up to 5 parameters give 6,328 of them, and with that
# many Gaussian dimensions one PPO update moves the log-probability ratios to +-86 (measured: exp overflows
# float32 and training stops on NaN). Its 133 groundings whose static preconditions can hold are kept; the
# others could never run (a skill whose preconditions fail is a one-step no-op).
HRL_SKILLS = {"cluttered_drawer": "static"}
HRL_SKILLS_WHY = {"cluttered_drawer": "133 of the 6,328 typed groundings: with all of them PPO's ratios overflow"}
# ... and its bound on the Gaussian's log std (SB3PPOConfig.max_log_std). On the Drawer, where most decisions are
# one-step low-level actions, the entropy bonus had raised it to 36 by 250k env steps (no success to pull it
# back), and at ~290k its square overflowed float32: training stopped on NaN. The Tower's run, whose decisions
# take more env steps, finished its 5e5 steps at 15-17 (s10); Cleanup's decisions resemble the Drawer's.
HRL_MAX_LOG_STD = {"cluttered_drawer": 2.0, "cleanup_table": 2.0}
# HRL's activations reach its decode unclipped: clipped to [0, 1] they tie once saturated and the arg-max picks
# by grounding order (HRL_ACTIVATION_BOXES in baselines/hrl.py). Entries before this have "unit".
HRL_ACTIVATIONS = "unbounded"
HRL_ACTIVATIONS_NOTE = ", unbounded skill activations (in [0, 1] they tie once saturated)"


def _from_slap_presets(env: str) -> dict[str, dict[str, BaselinePreset]]:
    """Presets for any env with SLAP presets (``slap_bench/harness/presets.py``), sized by its episode limit
    ``L`` and SLAP's settings: ``smoke`` trains ~2 episodes' worth of env steps (``2 L``) and uses SLAP's smoke
    shortcut data; ``default`` fits a few hours here; ``paper`` has the paper's values (appendix "Baselines
    Details"), with the paper's rules for what depends on the env (PPO rollouts of one episode, SAC+HER's
    1000 exploration episodes, SLAP's PPO per shortcut for Abstract Subgoals / HER).

    Skills run at most the planner's ``t_eval`` steps (as the planner's edges; Obstacle 2D uses its 50 too), and
    no-ops keep the grip (``noop_keeps_grip``): a ManiSkill gripper command is absolute, so the action box's
    centre would half-close the fingers."""
    from slap_bench.baselines.abstract_goals import AbstractHERConfig, AbstractSubgoalsConfig
    from slap_bench.baselines.hrl import HRLConfig, HRLMaskedConfig, MaskedPPOConfig
    from slap_bench.baselines.ppo import PPOBaselineConfig
    from slap_bench.baselines.sac_her import SACHERConfig
    from slap_bench.baselines.sb3_utils import SB3PPOConfig, SB3SACConfig
    from slap_bench.baselines.sol import SOLConfig
    from slap_bench.harness.envs import ENVS

    slap = PRESETS[env]
    limit = ENVS[env].system_factory()().max_episode_steps  # builds one system: only the episode limit is read
    measured = MEASURED_STEPS_PER_S.get(env, {})
    smoke_steps = 2 * limit

    def rate(method: str, budget: float) -> str:
        if method not in measured:
            return "throughput not measured here yet"
        steps_per_s, source = measured[method]
        hours = budget / steps_per_s / 3600
        return (f"measured ~{steps_per_s:.0f} env steps/s ({source} smoke run, 1 env, loaded 2-core CPU): "
                f"~{hours:.1f} h here at 1 env")

    def preset(method: str, name: str, description: str, config: Any, num_train_tasks: int,
               shortcut_data: bool = False) -> BaselinePreset:
        return BaselinePreset(name, description, slap[name if name in slap else "paper"].slap, num_train_tasks,
                              method, config, shortcut_data)

    def tasks(name: str) -> int:
        return slap[name].num_train_tasks

    skill_cap = {name: slap[name].slap.planner.t_eval for name in ("smoke", "default", "paper")}
    horizon = {name: slap[name].slap.shortcut_horizon for name in ("smoke", "default", "paper")}
    paper_ppo = slap["paper"].slap.ppo
    smoke_shortcuts = slap["smoke"].slap.max_shortcuts
    out: dict[str, dict[str, BaselinePreset]] = {}
    out["ppo"] = {
        "smoke": preset("ppo", "smoke", f"CI-sized: {smoke_steps} env steps (2 episodes of {limit}), 1 env, rollout 100, "
                        "batch 50, 2 epochs, 1 training task",
                        PPOBaselineConfig(SB3PPOConfig(smoke_steps, n_envs=1, n_steps=100, batch_size=50, n_epochs=2,
                                                       log_every=limit)), 1),
        "default": preset("ppo", "default", "5e5 env steps, 2 envs (SubprocVecEnv: one simulator per process), rollout "
                          f"{limit} (one episode) per env, paper PPO settings otherwise, 100 train-split tasks; "
                          + rate("ppo", 5e5),
                          PPOBaselineConfig(SB3PPOConfig(500_000, n_envs=2, n_steps=limit, log_every=limit * 10)), 100),
        "paper": preset("ppo", "paper", "Paper values: 1e6 env steps, batch 16, lr 3e-4, 10 epochs, gamma 0.99, entropy "
                        f"0.05, 64-64 tanh, rollout = episode length ({limit}) x 4 envs (SubprocVecEnv), 100 train-split "
                        "tasks; " + rate("ppo", 1e6),
                        PPOBaselineConfig(SB3PPOConfig(1_000_000, n_envs=4, n_steps=limit, log_every=limit * 20)), 100),
    }
    out["sac_her"] = {
        "smoke": preset("sac_her", "smoke", f"CI-sized: {smoke_steps} env steps, {limit} random steps first (one episode: "
                        "HER samples only finished episodes), buffer 10k, batch 32, 1 training task (goal state from a "
                        "Pure Planning solution of it)",
                        SACHERConfig(SB3SACConfig(smoke_steps, buffer_size=10_000, batch_size=32, learning_starts=limit,
                                                  log_every=limit)), 1),
        "default": preset("sac_her", "default", f"2e5 env steps, 10k random steps first ({10_000 // limit} episodes), "
                          "paper SAC+HER settings otherwise; " + rate("sac_her", 2e5),
                          SACHERConfig(SB3SACConfig(200_000, learning_starts=10_000, log_every=limit * 10)), 100),
        "paper": preset("sac_her", "paper", "Paper values: 1e6 env steps, lr 3e-4, buffer 1e6, batch 16, tau 0.005, "
                        "256-256, HER future with 4 sampled goals (ratio 0.8), exploration phase 1000 episodes "
                        f"({1000 * limit:.0e} random steps), goal radius 0.01, 100 train-split tasks; " + rate("sac_her", 1e6),
                        SACHERConfig(SB3SACConfig(1_000_000, learning_starts=min(1000 * limit, 1_000_000),
                                                  log_every=limit * 20)), 100),
    }
    # The GPU path (physx_cuda, one batched simulator): the paper's values with more envs, and as many gradient
    # steps per env step as the paper's settings (PPO: the same samples per update; SAC: one per env step).
    gpu_envs = 32
    out["ppo"]["gpu"] = preset(
        "ppo", "gpu", f"GPU: the paper preset (1e6 env steps, batch 16, 10 epochs, rollout {limit} per env) on "
        f"{gpu_envs} envs in one physx_cuda simulator (vec_env 'batched'); evaluation on physx_cpu as every entry's",
        PPOBaselineConfig(SB3PPOConfig(1_000_000, n_envs=gpu_envs, n_steps=limit, log_every=limit * 20,
                                       vec_env="batched", sim_backend="physx_cuda")), 100)
    out["sac_her"]["gpu"] = preset(
        "sac_her", "gpu", f"GPU: the paper preset on {gpu_envs} envs in one physx_cuda simulator (vec_env 'batched'), "
        f"{gpu_envs} gradient steps per vector step (the paper's one per env step), so the learner, not the "
        "simulator, sets its speed; evaluation on physx_cpu",
        SACHERConfig(SB3SACConfig(1_000_000, learning_starts=min(1000 * limit, 1_000_000), log_every=limit * 20,
                                  gradient_steps=gpu_envs, n_envs=gpu_envs, vec_env="batched",
                                  sim_backend="physx_cuda")), 100)
    hrl_skills = HRL_SKILLS.get(env, "all")
    skill_note = (", activations only for the grounded skills whose static preconditions can hold "
                  f"({HRL_SKILLS_WHY[env]})" if hrl_skills == "static" else "")
    hrl_log_std = HRL_MAX_LOG_STD.get(env)
    if hrl_log_std is not None:
        skill_note += f", the Gaussian's log std bounded by {hrl_log_std} (else it overflows: see HRL_MAX_LOG_STD)"
    skill_note += HRL_ACTIVATIONS_NOTE
    out["hrl"] = {
        "smoke": preset("hrl", "smoke", f"CI-sized: {smoke_steps} env steps, 1 env, rollout 32 decisions, batch 32, "
                        f"2 epochs, skills <= {skill_cap['smoke']} steps (t_eval){skill_note}, 1 training task",
                        HRLConfig(SB3PPOConfig(smoke_steps, n_envs=1, n_steps=32, batch_size=32, n_epochs=2,
                                               log_every=limit, max_log_std=hrl_log_std), skill_cap["smoke"], noop_keeps_grip=True,
                                  skills=hrl_skills, activations=HRL_ACTIVATIONS), 1),
        "default": preset("hrl", "default", "5e5 env steps, 2 envs (SubprocVecEnv), rollout 100 decisions per env, paper "
                          f"PPO settings otherwise, skills <= {skill_cap['default']} steps{skill_note}; " + rate("hrl", 5e5),
                          HRLConfig(SB3PPOConfig(500_000, n_envs=2, log_every=limit * 10, max_log_std=hrl_log_std), skill_cap["default"],
                                    noop_keeps_grip=True, skills=hrl_skills, activations=HRL_ACTIVATIONS), 100),
        "paper": preset("hrl", "paper", "Paper values: 1e6 env steps, PPO batch 16, lr 3e-4, 10 epochs, gamma 0.99, "
                        "entropy 0.05, 64-64 tanh, rollout 100 decisions x 4 envs (SubprocVecEnv), activation threshold "
                        f"0.5, skills <= {skill_cap['paper']} steps (the planner's t_eval; the reference caps PyBullet "
                        f"skills at 200){skill_note}, 100 train-split tasks; " + rate("hrl", 1e6),
                        HRLConfig(SB3PPOConfig(1_000_000, n_envs=4, log_every=limit * 20, max_log_std=hrl_log_std), skill_cap["paper"],
                                  noop_keeps_grip=True, skills=hrl_skills, activations=HRL_ACTIVATIONS), 100),
    }
    out["hrl_masked"] = {
        "smoke": preset("hrl_masked", "smoke", f"CI-sized: {smoke_steps} env steps, rollout 64 decisions, batch 32, "
                        f"2 epochs, skills <= {skill_cap['smoke']} steps, 1 training task",
                        HRLMaskedConfig(MaskedPPOConfig(smoke_steps, n_steps=64, batch_size=32, n_epochs=2,
                                                        log_every=limit), skill_cap["smoke"], noop_keeps_grip=True), 1),
        "default": preset("hrl_masked", "default", "5e5 env steps, rollout 512 decisions, batch 64, entropy 0.05, "
                          f"skills <= {skill_cap['default']} steps; " + rate("hrl_masked", 5e5),
                          HRLMaskedConfig(MaskedPPOConfig(500_000, log_every=limit * 10), skill_cap["default"],
                                          noop_keeps_grip=True), 100),
        "paper": preset("hrl_masked", "paper", "HRL's paper budget and PPO values (1e6 env steps, batch 16, lr 3e-4, "
                        "10 epochs, gamma 0.99, entropy 0.05, 64-64 tanh), rollout 512 decisions, skills <= "
                        f"{skill_cap['paper']} steps; " + rate("hrl_masked", 1e6),
                        HRLMaskedConfig(MaskedPPOConfig(1_000_000, batch_size=16, log_every=limit * 20),
                                        skill_cap["paper"], noop_keeps_grip=True), 100),
    }
    out["sol"] = {
        "smoke": preset("sol", "smoke", f"CI-sized: SLAP smoke shortcut data ({tasks('smoke')} task), {smoke_shortcuts} "
                        f"options, {smoke_steps} env steps, 256 samples per update, batch 64, 2 epochs",
                        SOLConfig(smoke_steps, n_steps=256, batch_size=64, n_epochs=2, max_options=smoke_shortcuts,
                                  log_every=limit, noop_keeps_grip=True), tasks("smoke"), shortcut_data=True),
        "default": preset("sol", "default", f"SLAP default shortcut data ({tasks('default')} tasks), 1e6 env steps, "
                          "paper SOL settings otherwise; " + rate("sol", 1e6),
                          SOLConfig(1_000_000, log_every=limit * 10, noop_keeps_grip=True), tasks("default"),
                          shortcut_data=True),
        "paper": preset("sol", "paper", "Paper values: 5e7 env steps (does not fit a 2-core CPU; "
                        + rate("sol", 5e7) + "), PPO lr 3e-4, gamma 0.995, GAE 0.98, controller entropy 0.01, skills "
                        "and options <= 100 steps, training episodes 2x the env limit, no controller penalty, SLAP "
                        f"paper shortcut data ({tasks('paper')} tasks)",
                        SOLConfig(50_000_000, log_every=limit * 100, noop_keeps_grip=True), tasks("paper"),
                        shortcut_data=True),
    }
    out["abstract_subgoals"] = {
        "smoke": preset("abstract_subgoals", "smoke", f"CI-sized: SLAP smoke shortcut data, {smoke_shortcuts} shortcuts x "
                        f"{limit} PPO steps, 1 env, rollout 100, batch 50, 2 epochs, entropy 0.01",
                        AbstractSubgoalsConfig(SB3PPOConfig(smoke_shortcuts * limit, n_steps=100, batch_size=50,
                                                            n_epochs=2, ent_coef=0.01, log_every=limit),
                                               steps_per_shortcut=limit, max_shortcuts=smoke_shortcuts),
                        tasks("smoke"), shortcut_data=True),
        "default": preset("abstract_subgoals", "default", "SLAP default shortcut data and PPO (rollout 100 x 2 envs, "
                          "batch 100, entropy 0.01), 100k steps per shortcut, 6e5 in all (SLAP default's budget); "
                          + rate("abstract_subgoals", 6e5),
                          AbstractSubgoalsConfig(SB3PPOConfig(600_000, n_envs=2, n_steps=100, batch_size=100,
                                                              ent_coef=0.01, log_every=limit * 10),
                                                 steps_per_shortcut=100_000), tasks("default"), shortcut_data=True),
        "paper": preset("abstract_subgoals", "paper", f"Paper values (SLAP's PPO): {tasks('paper')} tasks' shortcut data, "
                        f"{paper_ppo.total_timesteps} steps per shortcut, batch {paper_ppo.batch_size}, lr 3e-4, "
                        f"entropy 0.01, 1 env, rollout {paper_ppo.n_steps}; per shortcut: "
                        + rate("abstract_subgoals", paper_ppo.total_timesteps),
                        AbstractSubgoalsConfig(SB3PPOConfig(10**9, n_steps=paper_ppo.n_steps, batch_size=paper_ppo.batch_size,
                                                            ent_coef=0.01, log_every=limit * 20),
                                               steps_per_shortcut=paper_ppo.total_timesteps), tasks("paper"),
                        shortcut_data=True),
    }
    out["abstract_her"] = {
        "smoke": preset("abstract_her", "smoke", f"CI-sized: SLAP smoke shortcut data, {smoke_shortcuts} shortcuts x "
                        f"{limit // 2} SAC steps, buffer 1000, 19 relabelled goals per real one (ratio 0.95), batch 32, "
                        f"{horizon['smoke']} random steps first (one shortcut episode: HER samples only finished ones)",
                        AbstractHERConfig(SB3SACConfig(smoke_shortcuts * (limit // 2), buffer_size=1_000, batch_size=32,
                                                       learning_starts=horizon["smoke"], n_sampled_goal=19,
                                                       log_every=limit // 2),
                                          steps_per_shortcut=limit // 2, max_shortcuts=smoke_shortcuts),
                        tasks("smoke"), shortcut_data=True),
        "default": preset("abstract_her", "default", "SLAP default shortcut data, 50k steps per shortcut, 3e5 in all, "
                          f"{2 * horizon['default']} random steps first (2 shortcut episodes), paper Abstract HER settings "
                          "otherwise; " + rate("abstract_her", 3e5),
                          AbstractHERConfig(SB3SACConfig(300_000, buffer_size=1_000, learning_starts=2 * horizon["default"],
                                                         n_sampled_goal=19, log_every=limit * 10),
                                            steps_per_shortcut=50_000), tasks("default"), shortcut_data=True),
        "paper": preset("abstract_her", "paper", "Paper values: SAC+HER's (lr 3e-4, batch 16, tau 0.005, 256-256) with "
                        f"buffer 1000 and relabelling ratio 0.95 (19 goals), 2 x {horizon['paper']} random steps first "
                        f"(reference), {paper_ppo.total_timesteps} steps per shortcut (as SLAP), {tasks('paper')} tasks' "
                        "shortcut data; per shortcut: " + rate("abstract_her", paper_ppo.total_timesteps),
                        AbstractHERConfig(SB3SACConfig(10**9, buffer_size=1_000, learning_starts=2 * horizon["paper"],
                                                       n_sampled_goal=19, log_every=limit * 20),
                                          steps_per_shortcut=paper_ppo.total_timesteps), tasks("paper"),
                        shortcut_data=True),
    }
    return out


# Obstacle 2D keeps its hand-made presets (committed leaderboard results depend on them, verbatim); every
# other env with SLAP presets gets the derived ones.
_BUILDERS = {"obstacle2d": _obstacle2d}
_CACHE: dict[str, dict[str, dict[str, BaselinePreset]]] = {}


def baseline_presets(method: str, env: str) -> dict[str, BaselinePreset]:
    """The presets of ``method`` on ``env`` (empty if it has none there: no SLAP presets for ``env``)."""
    if env not in _BUILDERS and env not in PRESETS:
        return {}
    if env not in _CACHE:
        _CACHE[env] = _BUILDERS[env]() if env in _BUILDERS else _from_slap_presets(env)
    return _CACHE[env].get(method, {})
