"""Method registry: harness name -> implementation."""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path
from typing import Any

from tqdm.auto import tqdm

from slap_bench import slap
from slap_bench.baselines.pure_planning import PurePlanning
from slap_bench.harness.method import Method, RunContext, evaluate_planner
from slap_bench.planning.planner import Episode


def _baselines() -> list[Method]:
    """The learning baselines (baselines/, installed as slap_bench.baselines), each with its own presets."""
    from slap_bench.baselines.abstract_goals import AbstractHERBaseline, AbstractSubgoalsBaseline
    from slap_bench.baselines.hrl import HRLBaseline, HRLMaskedBaseline
    from slap_bench.baselines.ppo import PPOBaseline
    from slap_bench.baselines.sac_her import SACHERBaseline
    from slap_bench.baselines.sol import SOLBaseline

    return [PPOBaseline(), SACHERBaseline(), HRLBaseline(), HRLMaskedBaseline(), SOLBaseline(),
            AbstractSubgoalsBaseline(), AbstractHERBaseline()]


class Slap(Method):
    name = "slap"
    description = "Shortcut Learning for Abstract Planning: given options + PPO shortcuts, planned with Dijkstra"
    plans = True

    def library_dir(self, ctx: RunContext) -> Path:
        return ctx.out_dir / "shortcuts"

    def train(self, ctx: RunContext) -> dict[str, Any]:
        bar = tqdm(desc="train shortcuts", disable=not ctx.progress, leave=False)

        def progress(stage: str, done: int, total: int) -> None:
            bar.total = total
            bar.n = done
            bar.refresh()

        report = slap.train(
            ctx.system_factory, ctx.preset.slap, ctx.train_seeds, self.library_dir(ctx), ctx.seed, ctx.workers,
            progress,
        )
        bar.close()
        return {
            "candidates": report.candidates,
            "pruned": report.pruned,
            "learned": report.learned,
            "env_steps": report.env_steps,
            "wall_clock_s": {k: round(v, 2) for k, v in report.wall_clock_s.items()},
            "resumed": report.resumed,
            "shortcuts": report.shortcuts,
        }

    def evaluate(
        self, ctx: RunContext, task_seeds: list[int], video_dir: Path | None = None, num_videos: int = 0
    ) -> list[Episode]:
        system = ctx.eval_system()
        config = dataclasses.replace(ctx.preset.slap, planner=ctx.eval_planner())
        planner = slap.make_planner(system, config, self.library_dir(ctx))
        factory = functools.partial(slap.make_planner, config=config, library_dir=self.library_dir(ctx))
        return evaluate_planner(planner, system, task_seeds, self.name, video_dir, num_videos, ctx.progress,
                                (factory, ctx.eval_system_factory or ctx.system_factory, ctx.workers),
                                on_episode=ctx.on_episode)


METHODS: dict[str, Method] = {m.name: m for m in (Slap(), PurePlanning())}
METHODS.update({m.name: m for m in _baselines()})
