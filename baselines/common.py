"""Shared machinery of the learning baselines: the full-task MDP, episode recording, model storage and
learning curves.

Every baseline programs against :class:`~slap_bench.abstractions.system.System` only (``make_env``,
``reset``, ``perceive``, ``evaluate``, the atom table and the ground operators), so a new environment plugs
in by providing its ``System``. Networks act in ``[-1, 1]^d`` and :func:`~slap_bench.shortcuts.mdp.scale_action`
maps that to the env's one action box, as for SLAP's shortcut policies and the skills.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import random
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from slap_bench.abstractions.structs import Object, ObjectCentricState, to_numpy
from slap_bench.abstractions.system import SlapEnv, System
from slap_bench.harness.video import VideoRecorder
from slap_bench.io import (
    CorruptFileError,
    atomic_write_bytes,
    atomic_write_json,
    plain,
    sha256_bytes,
    sha256_file,
)
from slap_bench.planning.planner import Episode, Segment
from slap_bench.shortcuts.mdp import scale_action

MODEL_FORMAT_VERSION = 1


# ---- observations and actions -----------------------------------------------------------------------
def feature_objects(system: System) -> list[Object]:
    """Objects whose features the full-task policies observe: every object with features, in the
    system's fixed object order (fixed surfaces have none)."""
    return [o for o in system.objects if system.feature_dim(o.type) > 0]


def task_observation(state: ObjectCentricState, objects: Sequence[Object]) -> np.ndarray:
    """Object-centric observation of env 0: all objects' features concatenated, float32 ``(obs_dim,)``."""
    return state.projection(objects)[0]


def goal_observation_space(obs_dim: int, goal_dim: int, multi_hot: bool = False) -> gym.spaces.Dict:
    """The GoalEnv observation of the HER baselines: ``observation`` (every object's features, ``(obs_dim,)``),
    ``achieved_goal`` and ``desired_goal`` (``(goal_dim,)``: goal features, or multi-hot abstract states in
    ``[0, 1]``)."""
    low, high = (0.0, 1.0) if multi_hot else (-np.inf, np.inf)
    goal = gym.spaces.Box(low, high, shape=(goal_dim,), dtype=np.float32)
    features = gym.spaces.Box(-np.inf, np.inf, shape=(obs_dim,), dtype=np.float32)
    return gym.spaces.Dict({"observation": features, "achieved_goal": goal, "desired_goal": goal})


def hold_action(system: System, state: ObjectCentricState | None = None) -> np.ndarray:
    """The env action of a no-op: the centre of the action box (zero deltas, grip unchanged in 2-D).

    With ``state`` (for envs whose gripper command is absolute, e.g. ManiSkill's Panda, where the centre
    would half-close the fingers and drop a held block), the gripper dimension (the last) is the robot's
    ``grip`` feature instead: the command that keeps the current hold state (as SLAP's ``keep_grip``).
    """
    action = scale_action(system, np.zeros(system.action_space.shape[0]))
    robots = [o for o in system.objects if o.type == system.robot_type]
    if state is not None and robots and "grip" in system.feature_names.get(system.robot_type, ()):
        action[-1] = float(np.asarray(to_numpy(state.get(robots[0], "grip"))).reshape(-1)[0])
    return action


def env_success(env: SlapEnv) -> bool:
    return bool(np.asarray(env.evaluate()["success"]).reshape(-1)[0])


def seed_everything(seed: int) -> None:
    """Seed Python, numpy and torch; one torch thread (CPU determinism, and polite on a shared machine)."""
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)
    torch.set_num_threads(1)


# ---- the full-task MDP ------------------------------------------------------------------------------
class TaskEnv(gym.Env):
    """The full task as a single-env gymnasium MDP (SB3-compatible): reset to a training task (drawn with
    the env's seeded generator, or ``options["task_seed"]``), observe all objects' features, act in
    ``[-1, 1]^d``, reward −1 per step, terminate on the env's success, truncate at ``max_steps``."""

    metadata = {"render_modes": []}

    def __init__(self, system_factory: Callable[[], System], task_seeds: Sequence[int], max_steps: int | None = None):
        self.system = system_factory()
        self.env = self.system.make_env(1)
        self.task_seeds = [int(s) for s in task_seeds]
        self.objects = feature_objects(self.system)
        self.max_steps = int(max_steps or self.system.max_episode_steps)
        dim = sum(self.system.feature_dim(o.type) for o in self.objects)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(dim,), dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(self.system.action_space.shape[0],), dtype=np.float32)
        self._t = 0
        self.env_steps = 0

    def _reset_task(self, options: dict[str, Any] | None) -> ObjectCentricState:
        if options and "task_seed" in options:
            task = int(options["task_seed"])
        else:
            task = self.task_seeds[int(self.np_random.integers(len(self.task_seeds)))]
        self.system.reset(self.env, task)
        self._t = 0
        return self.system.perceive(self.env)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        return task_observation(self._reset_task(options), self.objects), {}

    def reset_state(self, seed: int | None = None) -> ObjectCentricState:
        """Reset to a training task (for hand-written training loops); returns the object-centric state."""
        gym.Env.reset(self, seed=seed)
        return self._reset_task(None)

    @property
    def out_of_time(self) -> bool:
        return self._t >= self.max_steps

    def skill_step(self, env_action: np.ndarray, label: str) -> tuple[ObjectCentricState, bool, bool]:
        """The ``StepFn`` of :func:`slap_bench.baselines.hierarchy.run_skill` in training."""
        state, success = self.step_env(env_action)
        return state, success, self.out_of_time

    def step_env(self, env_action: np.ndarray) -> tuple[ObjectCentricState, bool]:
        """One env step with an env-space action; returns the new state and the task's success."""
        self.env.step(np.asarray(env_action, dtype=np.float32)[None])
        self._t += 1
        self.env_steps += 1
        return self.system.perceive(self.env), env_success(self.env)

    def step(self, action: np.ndarray):
        state, success = self.step_env(scale_action(self.system, action))
        truncated = self._t >= self.max_steps and not success
        info = {"is_success": success, "env_steps": 1, "episode_env_steps": self._t}
        return task_observation(state, self.objects), -1.0, success, truncated, info


# ---- evaluation episodes ----------------------------------------------------------------------------
class EpisodeRunner:
    """Runs one evaluation episode of a non-planning method in a real env and records it exactly like the
    planner does: every env action (float32, env space), env steps per segment (a run of one label),
    success from ``env.evaluate()``, ``plan_length`` = executed steps, or ``max_episode_steps`` on failure.
    """

    def __init__(self, system: System, env: SlapEnv, task_seed: int, recorder: VideoRecorder | None = None):
        self.system = system
        self.env = env
        self.task_seed = task_seed
        self.recorder = recorder
        self.limit = system.max_episode_steps
        system.reset(env, task_seed)
        if recorder is not None:
            recorder.capture(env, "start")
        self.state = system.perceive(env)
        self.actions: list[np.ndarray] = []
        self.segments: list[Segment] = []
        self.success = env_success(env)
        self.decision_time_s = 0.0
        self._open = False  # the last segment still takes steps of the same label

    @property
    def steps(self) -> int:
        return len(self.actions)

    @property
    def done(self) -> bool:
        return self.success or self.steps >= self.limit

    def step(self, env_action: np.ndarray, label: str, is_shortcut: bool = False,
             shortcut_id: str | None = None) -> ObjectCentricState:
        action = np.asarray(env_action, dtype=np.float32).reshape(-1)
        self.actions.append(action)
        self.env.step(action[None])
        self.state = self.system.perceive(self.env)
        self.success = env_success(self.env)
        if self.recorder is not None:
            self.recorder.capture(self.env, label)
        last = self.segments[-1] if self.segments else None
        if self._open and last is not None and last.label == label and last.shortcut_id == shortcut_id:
            last.steps += 1
            last.planned_steps = last.steps
        else:
            self.segments.append(Segment(label, is_shortcut, shortcut_id, 1, 1, False))
            self._open = True
        return self.state

    def end_segment(self, reached: bool) -> None:
        """Close the current segment (one skill or option call), recording whether it reached its target."""
        if self._open and self.segments:
            self.segments[-1].reached = reached
        self._open = False

    def finish(self, failure: str | None = None) -> Episode:
        if self._open and self.segments:
            self.end_segment(self.success)
        if self.success:
            failure = None
        elif failure is None:
            failure = "episode step limit reached" if self.steps >= self.limit else "policy stopped"
        return Episode(
            self.task_seed, self.success, self.steps if self.success else self.limit, self.steps,
            self.decision_time_s, 0, 0, self.segments, self.actions, failure=failure,
        )


def evaluate_episodes(
    system: System,
    task_seeds: list[int],
    label: str,
    run: Callable[[EpisodeRunner], None],
    video_dir: Path | None = None,
    num_videos: int = 0,
    on_episode: Callable[[Episode], None] | None = None,
) -> list[Episode]:
    """One episode per task seed; ``run(runner)`` acts until ``runner.done`` (or gives up);
    ``on_episode`` is called with each episode as soon as it ends."""
    episodes = []
    for i, seed in enumerate(task_seeds):
        record = video_dir is not None and i < num_videos
        env = system.make_env(1, render=record)
        recorder = VideoRecorder(video_dir / f"{label}_task{seed}.mp4") if record else None
        runner = EpisodeRunner(system, env, seed, recorder)
        run(runner)
        episodes.append(runner.finish())
        if recorder is not None:
            recorder.save()
        if on_episode is not None:
            on_episode(episodes[-1])
    return episodes


def replay_steps(system: System, task_seed: int, actions: np.ndarray) -> Iterator[Any]:
    """Replay recorded env actions ``(T, act_dim)`` from the task's reset in a one-env env: yields the env
    after the reset and after each action (``T + 1`` times, the same env object)."""
    env = system.make_env(1)
    system.reset(env, task_seed)
    yield env
    for a in actions:
        env.step(np.asarray(a, dtype=np.float32)[None])
        yield env


def replayed_env(system: System, task_seed: int, actions: np.ndarray) -> Any:
    """A one-env env reset to the task and stepped through recorded env actions ``(T, act_dim)``."""
    *_, env = replay_steps(system, task_seed, actions)
    return env


def replay_actions(system: System, task_seed: int, actions: np.ndarray) -> tuple[bool, int]:
    """Replay recorded env actions from the task's reset: (success at the end, steps replayed)."""
    return env_success(replayed_env(system, task_seed, actions)), len(actions)


# ---- configs, fingerprints and the model store ------------------------------------------------------
def fingerprint(**parts: Any) -> str:
    return hashlib.sha1(json.dumps(plain(parts), sort_keys=True, default=str).encode()).hexdigest()[:16]


def state_dict_bytes(module: torch.nn.Module | dict[str, torch.Tensor]) -> bytes:
    state = module.state_dict() if isinstance(module, torch.nn.Module) else module
    buffer = io.BytesIO()
    torch.save({k: v.detach().cpu().clone() for k, v in state.items()}, buffer)
    return buffer.getvalue()


@dataclass
class ModelStore:
    """A baseline's trained model under ``root`` (``OUT/<env>/<method>/<preset>/seed<S>/model``)::

        manifest.json   format version, method, settings fingerprint, status, sha256 of every file, report
        *.pt            torch state_dicts (loaded with ``weights_only=True``; nothing is ever unpickled)

    Every file is written atomically and the manifest last, so a killed run leaves either a finished
    model or none. A manifest made with other settings is refused (``FileExistsError``); a file that does
    not match its recorded hash raises :class:`CorruptFileError`.
    """

    root: Path
    method: str
    fingerprint: str
    manifest: dict[str, Any] = field(default_factory=dict)

    @property
    def manifest_path(self) -> Path:
        return self.root / "manifest.json"

    def finished(self) -> bool:
        if not self.manifest_path.exists():
            return False
        try:
            data = json.loads(self.manifest_path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise CorruptFileError(f"{self.manifest_path} is not valid JSON ({exc}); delete {self.root} to retrain") from None
        if data.get("version") != MODEL_FORMAT_VERSION or data.get("method") != self.method:
            raise CorruptFileError(f"{self.manifest_path} is not a {self.method} model manifest; delete {self.root}")
        if data.get("fingerprint") != self.fingerprint:
            raise FileExistsError(
                f"{self.root} holds a {self.method} model made with other settings (preset, seed or training "
                f"tasks); use another --out or delete {self.root}"
            )
        for name, digest in data["files"].items():
            path = self.root / name
            if not path.exists() or sha256_file(path) != digest:
                raise CorruptFileError(
                    f"checkpoint {path} is missing or does not match the sha256 in {self.manifest_path}; "
                    f"delete {self.root} to retrain"
                )
        self.manifest = data
        return data.get("status") == "done"

    def save(self, tensors: dict[str, torch.nn.Module | dict[str, torch.Tensor]], report: dict[str, Any],
             meta: dict[str, Any] | None = None) -> None:
        files = {}
        for name, module in tensors.items():
            raw = state_dict_bytes(module)
            atomic_write_bytes(self.root / name, raw)
            files[name] = sha256_bytes(raw)
        self.manifest = {"version": MODEL_FORMAT_VERSION, "method": self.method, "fingerprint": self.fingerprint,
                         "status": "done", "files": files, "meta": meta or {}, "report": report}
        atomic_write_json(self.manifest_path, self.manifest)

    def load_state(self, name: str) -> dict[str, torch.Tensor]:
        path = self.root / name
        try:
            return torch.load(path, map_location="cpu", weights_only=True)
        except Exception as exc:
            raise CorruptFileError(f"cannot load checkpoint {path}: {exc}") from None


@dataclass
class TrainingCheckpoint:
    """The progress of an unfinished training run (``model/in_progress.pt``), so that a stopped run resumes
    where it was instead of starting again: tensors, numbers and strings only, written atomically and read
    with ``weights_only=True``, tagged with the model store's settings fingerprint. A checkpoint made with
    other settings is refused, like a finished model (:class:`ModelStore`); it is removed once the model is
    saved. A resumed run is not bit-identical to an uninterrupted one (the envs restart their episodes)."""

    path: Path
    fingerprint: str

    def load(self) -> dict[str, Any] | None:
        if not self.path.exists():
            return None
        try:
            state = torch.load(self.path, map_location="cpu", weights_only=True)
        except Exception as exc:
            raise CorruptFileError(f"cannot load {self.path}: {exc}; delete it to train from scratch") from None
        if not isinstance(state, dict) or state.get("fingerprint") != self.fingerprint:
            raise FileExistsError(
                f"{self.path} is an unfinished run made with other settings (preset, seed or training tasks); "
                f"use another --out or delete {self.path}"
            )
        return state

    def save(self, state: dict[str, Any]) -> None:
        buffer = io.BytesIO()
        torch.save({**state, "fingerprint": self.fingerprint}, buffer)
        atomic_write_bytes(self.path, buffer.getvalue())

    def clear(self) -> None:
        self.path.unlink(missing_ok=True)


class SaveSchedule:
    """When a periodic training checkpoint is due: at the first check at or past each multiple of ``every``
    env steps, never at or past the budget (the finished model is saved then instead). Shared by the SB3
    callback (:func:`slap_bench.baselines.sb3_utils.make_monitor`) and :class:`LoopCheckpoint`."""

    def __init__(self, every: int) -> None:
        self.every = max(1, int(every))
        self._next = self.every

    def due(self, env_steps: int, budget: int) -> bool:
        """True (and the next save moves on) when a checkpoint should be written now."""
        if env_steps < self._next or env_steps >= budget:
            return False
        self.skip_to(env_steps)
        return True

    def skip_to(self, env_steps: int) -> None:
        """Moves the next save past ``env_steps`` (after a save, or a resume from that many steps)."""
        while self._next <= env_steps:
            self._next += self.every


class LoopCheckpoint:
    """Periodic checkpoints of a hand-written PPO loop (``hrl_masked``, ``sol``), in a
    :class:`TrainingCheckpoint`: at an update boundary every ``every`` env steps, the network, its optimizer,
    the minibatch generator, torch's global RNG (action sampling), the env step count, the loop's own
    counters and the learning curve. :meth:`resume` puts them back into a freshly built loop."""

    def __init__(self, checkpoint: TrainingCheckpoint, every: int) -> None:
        self.checkpoint = checkpoint
        self.schedule = SaveSchedule(every)
        self.resumed_from = 0
        self.resumed_wall_clock_s = 0.0

    def resume(self, net: torch.nn.Module, optimizer: torch.optim.Optimizer, generator: torch.Generator, env: Any,
               curves: CurveLogger) -> dict[str, Any] | None:
        """Restore the last checkpoint, if any; returns its saved counters (None when starting afresh)."""
        state = self.checkpoint.load()
        if state is None:
            return None
        net.load_state_dict(state["net"])
        optimizer.load_state_dict(state["optimizer"])
        generator.set_state(state["generator"])
        torch.set_rng_state(state["torch_rng"])
        env.env_steps = self.resumed_from = int(state["env_steps"])
        curves.restore(state["curves"])
        self.resumed_wall_clock_s = float(state["curves"]["wall_clock_s"])
        self.schedule.skip_to(env.env_steps)
        return state["counters"]

    def first_seed(self, seed: int) -> int:
        """Seed of the run's first episode: ``seed``, or after a resume one derived from it and the step count
        (the envs start new episodes, drawn reproducibly)."""
        if not self.resumed_from:
            return seed
        return int(np.random.SeedSequence([seed, self.resumed_from]).generate_state(1)[0])

    def maybe_save(self, net: torch.nn.Module, optimizer: torch.optim.Optimizer, generator: torch.Generator, env: Any,
                   curves: CurveLogger, counters: dict[str, Any], budget: int) -> None:
        if not self.schedule.due(env.env_steps, budget):
            return
        self.checkpoint.save({
            "env_steps": int(env.env_steps), "episodes": int(counters.get("episodes", 0)), "counters": counters,
            "net": net.state_dict(), "optimizer": optimizer.state_dict(), "generator": generator.get_state(),
            "torch_rng": torch.get_rng_state(), "curves": curves.state(),
        })

    def report(self) -> dict[str, Any]:
        return {"resumed_from_env_steps": self.resumed_from,
                "resumed_from_wall_clock_s": round(self.resumed_wall_clock_s, 2)}


# ---- learning curves --------------------------------------------------------------------------------
CURVE_FIELDS = ("env_steps", "episodes", "success_rate", "plan_length_mean", "wall_clock_s")


class CurveLogger:
    """Success rate and plan length of training episodes vs env steps, one row per ``every`` env steps
    (episodes finished since the previous row; a failed episode counts ``fail_length`` steps), written to
    ``curves.csv`` (atomically rewritten) and, when TensorBoard is installed, to ``tensorboard/``.
    :meth:`plot` draws ``curves.png`` with matplotlib."""

    def __init__(self, out_dir: Path, every: int, fail_length: int, title: str = "") -> None:
        self.out_dir = out_dir
        self.every = max(1, int(every))
        self.fail_length = fail_length
        self.title = title
        self.rows: list[dict[str, float]] = []
        self._pending: list[tuple[bool, int]] = []
        self._episodes = 0
        self._next = self.every
        self._started = time.perf_counter()
        self._tb = None
        try:  # optional: only if tensorboard is installed (not a dependency)
            from torch.utils.tensorboard import SummaryWriter

            self._tb = SummaryWriter(str(out_dir / "tensorboard"))
        except Exception:
            self._tb = None

    def episode(self, success: bool, length: int) -> None:
        self._pending.append((bool(success), int(length) if success else self.fail_length))
        self._episodes += 1

    def steps(self, env_steps: int, final: bool = False) -> None:
        if env_steps < self._next and not (final and self._pending):
            return
        while self._next <= env_steps:
            self._next += self.every
        ok = [s for s, _ in self._pending]
        row = {
            "env_steps": int(env_steps),
            "episodes": self._episodes,
            "success_rate": float(np.mean(ok)) if ok else float("nan"),
            "plan_length_mean": float(np.mean([n for _, n in self._pending])) if ok else float("nan"),
            "wall_clock_s": round(time.perf_counter() - self._started, 2),
        }
        self._pending = []
        self.rows.append(row)
        self._write()
        if self._tb is not None and ok:
            self._tb.add_scalar("train/success_rate", row["success_rate"], env_steps)
            self._tb.add_scalar("train/plan_length", row["plan_length_mean"], env_steps)

    def _write(self) -> None:
        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, fieldnames=CURVE_FIELDS)
        writer.writeheader()
        writer.writerows(self.rows)
        atomic_write_bytes(self.out_dir / "curves.csv", buffer.getvalue().encode())

    def state(self) -> dict[str, Any]:
        """What a resumed run needs to continue the curve (plain numbers, for :class:`TrainingCheckpoint`)."""
        return {"rows": [dict(r) for r in self.rows], "pending": [[int(s), n] for s, n in self._pending],
                "episodes": self._episodes, "next": self._next,
                "wall_clock_s": round(time.perf_counter() - self._started, 2)}

    def restore(self, state: dict[str, Any]) -> None:
        """Continue the curve of a stopped run (its rows and wall clock carry on)."""
        self.rows = [dict(r) for r in state["rows"]]
        self._pending = [(bool(s), int(n)) for s, n in state["pending"]]
        self._episodes, self._next = int(state["episodes"]), int(state["next"])
        self._started = time.perf_counter() - float(state["wall_clock_s"])
        self._write()

    def close(self, env_steps: int) -> None:
        self.steps(env_steps, final=True)
        if self._tb is not None:
            self._tb.close()
        self.plot()

    def plot(self) -> Path | None:
        if not self.rows:
            return None
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        x = [r["env_steps"] for r in self.rows]
        fig, axes = plt.subplots(1, 2, figsize=(9, 3.2))
        axes[0].plot(x, [r["success_rate"] for r in self.rows], marker=".")
        axes[0].set_ylim(-0.05, 1.05)
        axes[0].set_ylabel("training success rate")
        axes[1].plot(x, [r["plan_length_mean"] for r in self.rows], marker=".")
        axes[1].set_ylabel("plan length (env steps)")
        for ax in axes:
            ax.set_xlabel("env steps")
            ax.grid(alpha=0.3)
        if self.title:
            fig.suptitle(self.title)
        fig.tight_layout()
        buffer = io.BytesIO()
        fig.savefig(buffer, format="png", dpi=100)
        plt.close(fig)
        path = self.out_dir / "curves.png"
        atomic_write_bytes(path, buffer.getvalue())
        return path
