"""Pure Planning: SLAP's abstract planner and online execution with the given options only."""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

from slap_bench.harness.method import Method, RunContext, evaluate_planner
from slap_bench.planning.planner import AbstractPlanner, Episode


class PurePlanning(Method):
    name = "pure_planning"
    needs_training = False
    plans = True
    description = "abstract planning graph + path-dependent Dijkstra over the given options, no learning"

    def train(self, ctx: RunContext) -> dict[str, Any]:
        return {}

    def evaluate(
        self, ctx: RunContext, task_seeds: list[int], video_dir: Path | None = None, num_videos: int = 0
    ) -> list[Episode]:
        system, config = ctx.eval_system(), ctx.eval_planner()
        # The factory builds one planner per worker process (a partial of the class pickles).
        factory = functools.partial(AbstractPlanner, config=config)
        return evaluate_planner(AbstractPlanner(system, config), system, task_seeds, self.name, video_dir,
                                num_videos, ctx.progress,
                                (factory, ctx.eval_system_factory or ctx.system_factory, ctx.workers),
                                on_episode=ctx.on_episode)
