"""The interface every method (SLAP and each baseline) implements for the harness."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from tqdm.auto import tqdm

from slap_bench.abstractions.system import System
from slap_bench.harness.presets import MethodPreset, Preset
from slap_bench.harness.video import VideoRecorder
from slap_bench.leaderboard.registry import MethodCard
from slap_bench.planning.planner import AbstractPlanner, Episode, PlannerConfig


@dataclass
class RunContext:
    """One (method, env, preset, training seed) run. Training uses ``system_factory`` (the training task
    distribution); evaluation uses ``eval_system_factory`` (the split's env kwargs, e.g. more objects)."""

    env_name: str
    preset: Preset | MethodPreset
    system_factory: Callable[[], System]
    train_seeds: list[int]
    seed: int
    out_dir: Path
    workers: int = 1
    progress: bool = True
    eval_system_factory: Callable[[], System] | None = None
    # Called with each episode as soon as it ends (the harness logs it to disk, see harness.episode_log).
    on_episode: Callable[[Episode], None] | None = None
    # PlannerConfig fields changed at evaluation only (``--planner``): training, and so the trained model
    # and its fingerprint, keep the preset's planner.
    planner_overrides: dict[str, Any] = field(default_factory=dict)

    def eval_system(self) -> System:
        return (self.eval_system_factory or self.system_factory)()

    def eval_planner(self) -> PlannerConfig:
        """The planner configuration to evaluate with: the preset's, with ``planner_overrides`` applied."""
        return replace(self.preset.slap.planner, **self.planner_overrides)


class Method(ABC):
    """A method under the harness (``python -m slap_bench.run --method``).

    ``train`` runs once per training seed (``ctx.seed``; once in all if ``needs_training`` is false) and
    loads what an earlier call left under ``ctx.out_dir`` instead of training again; ``evaluate`` plays one
    episode per task seed. A method may define ``presets(env) -> dict[str, Preset | MethodPreset]`` (its
    own hyperparameters per env); without it, it runs with SLAP's presets of the env.
    """

    name: str
    needs_training: bool = True
    description: str = ""
    plans: bool = False  # evaluates with the abstract planner (ctx.eval_planner()), so --planner applies
    # The leaderboard card (display name, variant, inputs used, hence the track) of a method that is not
    # registered in slap_bench/leaderboard/registry.py: a method of your own (docs/adding_a_method.md).
    card: MethodCard | None = None

    @abstractmethod
    def train(self, ctx: RunContext) -> dict[str, Any]:
        """Train what is missing under ``ctx.out_dir`` (or load it); return a plain-data report."""

    @abstractmethod
    def evaluate(
        self, ctx: RunContext, task_seeds: list[int], video_dir: Path | None = None, num_videos: int = 0
    ) -> list[Episode]:
        """Run one evaluation episode per task seed."""


def _solve_task(job: tuple[int, Callable[[System], AbstractPlanner], Callable[[], System], int]) -> tuple[int, Episode]:
    index, planner_factory, system_factory, seed = job
    system = system_factory()
    return index, planner_factory(system).solve(system.make_env(1), seed)


def evaluate_planner(
    planner: AbstractPlanner,
    system: System,
    task_seeds: list[int],
    label: str,
    video_dir: Path | None = None,
    num_videos: int = 0,
    progress: bool = True,
    parallel: tuple[Callable[[System], AbstractPlanner], Callable[[], System], int] | None = None,
    on_episode: Callable[[Episode], None] | None = None,
) -> list[Episode]:
    """Episodes of a planner-based method, in ``task_seeds`` order; the first ``num_videos`` are recorded
    to ``video_dir``; ``on_episode`` is called with each episode as soon as it ends.

    ``parallel=(planner_factory, system_factory, workers)`` solves the tasks that are not recorded in
    ``workers`` processes (both factories picklable). Every task gets a fresh env and the planner keeps no
    state between tasks, so the episodes are the same as in one process."""
    recorded = task_seeds[:num_videos] if video_dir is not None else []
    if parallel is not None and parallel[2] > 1 and len(task_seeds) - len(recorded) > 1:
        import multiprocessing as mp

        planner_factory, system_factory, workers = parallel
        rest = task_seeds[len(recorded):]
        episodes = evaluate_planner(planner, system, recorded, label, video_dir, num_videos, progress,
                                    on_episode=on_episode)
        finished: dict[int, Episode] = {}
        with mp.get_context("spawn").Pool(min(workers, len(rest))) as pool:
            jobs = [(i, planner_factory, system_factory, seed) for i, seed in enumerate(rest)]
            results = pool.imap_unordered(_solve_task, jobs)  # log each episode as it ends, not in order
            for i, episode in tqdm(results, total=len(rest), desc=f"eval {label}", disable=not progress,
                                   leave=False):
                finished[i] = episode
                if on_episode is not None:
                    on_episode(episode)
        return episodes + [finished[i] for i in range(len(rest))]
    episodes = []
    for i, seed in enumerate(tqdm(task_seeds, desc=f"eval {label}", disable=not progress, leave=False)):
        record = video_dir is not None and i < num_videos
        env = system.make_env(1, render=record)
        recorder = VideoRecorder(video_dir / f"{label}_task{seed}.mp4") if record else None
        hook = recorder.capture if recorder is not None else None
        if recorder is not None:
            system.reset(env, seed)
            recorder.capture(env, "start")
        episodes.append(planner.solve(env, seed, on_step=hook))
        if recorder is not None:
            recorder.save()
        if on_episode is not None:
            on_episode(episodes[-1])
    return episodes
