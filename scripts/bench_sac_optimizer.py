"""SB3 SAC + HER env steps per second with torch's default Adam, ``foreach`` and ``fused`` (why
``baselines/sac_her.py`` uses fused Adam). A dummy goal env (12-D observation, 14-atom multi-hot goals, 3-D
actions), the Abstract HER settings: 256-256 net, batch 16, buffer 1000, 19 relabelled goals, one gradient
step per env step.

    python scripts/bench_sac_optimizer.py            # all three, 2,000 timed steps each
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
import torch


class DummyGoalEnv(gym.Env):
    def __init__(self) -> None:
        goal = gym.spaces.Box(0, 1, (14,), np.float32)
        self.observation_space = gym.spaces.Dict({"observation": gym.spaces.Box(-5, 5, (12,), np.float32),
                                                  "achieved_goal": goal, "desired_goal": goal})
        self.action_space = gym.spaces.Box(-1, 1, (3,), np.float32)
        self.rng = np.random.default_rng(0)
        self.t = 0

    def _obs(self) -> dict[str, np.ndarray]:
        return {"observation": self.rng.normal(size=12).astype(np.float32),
                "achieved_goal": (self.rng.random(14) > 0.5).astype(np.float32),
                "desired_goal": np.ones(14, np.float32)}

    def reset(self, seed=None, options=None):
        self.t = 0
        return self._obs(), {}

    def step(self, action):
        self.t += 1
        return self._obs(), -1.0, False, self.t >= 50, {}

    def compute_reward(self, achieved, desired, info):
        return -(np.abs(achieved - desired).sum(-1) > 0.5).astype(np.float32)


def steps_per_second(optimizer: str, steps: int) -> float:
    from stable_baselines3 import SAC
    from stable_baselines3.her.her_replay_buffer import HerReplayBuffer

    extra = {} if optimizer == "default" else {"optimizer_kwargs": {optimizer: True}}
    model = SAC("MultiInputPolicy", DummyGoalEnv(), buffer_size=1000, batch_size=16, learning_starts=100,
                replay_buffer_class=HerReplayBuffer, replay_buffer_kwargs={"n_sampled_goal": 19},
                policy_kwargs=dict(net_arch=[256, 256], **extra), seed=0, device="cpu")
    model.learn(200)  # past learning_starts
    started = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    return steps / (time.perf_counter() - started)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--optimizers", nargs="+", default=["default", "foreach", "fused"],
                        choices=["default", "foreach", "fused"])
    args = parser.parse_args()
    torch.set_num_threads(1)
    for name in args.optimizers:
        print(f"{name}: {steps_per_second(name, args.steps):.0f} env steps/s", flush=True)


if __name__ == "__main__":
    main()
