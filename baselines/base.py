"""The shared skeleton of a learning baseline: its presets, model store, resume and evaluation entry."""

from __future__ import annotations

import time
from abc import abstractmethod
from pathlib import Path
from typing import Any

from slap_bench.baselines.common import ModelStore, TrainingCheckpoint, fingerprint
from slap_bench.harness.method import Method, RunContext
from slap_bench.harness.presets import MethodPreset, Preset
from slap_bench.io import plain
from slap_bench.planning.planner import Episode


class BaselineMethod(Method):
    """A baseline with its own presets (``smoke``, ``default``, ``paper``; see :mod:`slap_bench.baselines.presets`)
    and a model under ``ctx.out_dir / "model"`` that a rerun loads instead of retraining.

    Subclasses implement :meth:`fit` (train from scratch, return ``(tensors, report, meta)``) and
    :meth:`rollout` (rebuild the policy from the store, play the evaluation episodes). A method of your own
    (docs/adding_a_method.md) also overrides :meth:`presets`, returning ``MethodPreset``s.
    """

    uses_shortcut_data = False

    def presets(self, env: str) -> dict[str, Preset | MethodPreset]:
        from slap_bench.baselines.presets import baseline_presets

        return baseline_presets(self.name, env)

    def library_dir(self, ctx: RunContext) -> Path:
        return ctx.out_dir / "model"

    def config(self, ctx: RunContext) -> Any:
        """The preset's method config: a baseline preset of this method, or a ``MethodPreset``'s ``config``."""
        config = getattr(ctx.preset, "config", None)
        owner = self.name if isinstance(ctx.preset, MethodPreset) else getattr(ctx.preset, "method", None)
        if owner != self.name or config is None:
            raise ValueError(f"preset {ctx.preset.name!r} is not a {self.name} preset; use {self.name}'s presets")
        return config

    def store(self, ctx: RunContext) -> ModelStore:
        parts: dict[str, Any] = {
            "method": self.name, "config": plain(self.config(ctx)), "train_seeds": list(ctx.train_seeds),
            "seed": ctx.seed, "env_kwargs": dict(ctx.system_factory().env_kwargs),
        }
        if self.uses_shortcut_data:
            parts["slap"] = plain(ctx.preset.slap)
        return ModelStore(self.library_dir(ctx), self.name, fingerprint(**parts))

    def train(self, ctx: RunContext) -> dict[str, Any]:
        store = self.store(ctx)
        if store.finished():
            return {**store.manifest["report"], "resumed": True}
        ctx.out_dir.mkdir(parents=True, exist_ok=True)
        started = time.perf_counter()
        tensors, report, meta = self.fit(ctx)
        # A resumed run's training time includes the processes before its checkpoint (as its curves' clock does).
        before = float(report.get("resumed_from_wall_clock_s", 0.0))
        report.setdefault("wall_clock_s", {})["train"] = round(before + time.perf_counter() - started, 2)
        report["resumed"] = False
        store.save(tensors, report, meta)
        self.checkpoint(ctx).clear()
        return report

    def checkpoint(self, ctx: RunContext) -> TrainingCheckpoint:
        """Where :meth:`fit` keeps the progress of an unfinished run (methods that support resuming use it)."""
        store = self.store(ctx)
        return TrainingCheckpoint(store.root / "in_progress.pt", store.fingerprint)

    def evaluate(
        self, ctx: RunContext, task_seeds: list[int], video_dir: Path | None = None, num_videos: int = 0
    ) -> list[Episode]:
        store = self.store(ctx)
        if not store.finished():
            raise FileNotFoundError(f"no finished {self.name} model in {store.root}; train first")
        return self.rollout(ctx, store, task_seeds, video_dir, num_videos)

    @abstractmethod
    def fit(self, ctx: RunContext) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:
        """Train; return (state_dicts or modules by file name, plain-data report, meta for loading)."""

    @abstractmethod
    def rollout(self, ctx: RunContext, store: ModelStore, task_seeds: list[int], video_dir: Path | None,
                num_videos: int) -> list[Episode]:
        """Load the model from ``store`` and run one evaluation episode per task seed."""
