"""Method registry: harness name -> implementation."""

from __future__ import annotations

import dataclasses
import functools
import importlib
import re
from pathlib import Path
from typing import Any

from tqdm.auto import tqdm

from slap_bench import slap
from slap_bench.baselines.pure_planning import PurePlanning
from slap_bench.harness.method import Method, RunContext, evaluate_planner
from slap_bench.leaderboard.registry import METHOD_CARDS, USES_FLAGS, MethodCard, uses_violations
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


def get_method(spec: str) -> Method:
    """A registered method by name, or a method of your own as ``module:ClassName`` (docs/adding_a_method.md):
    a :class:`Method` subclass (or instance) with a name of its own and a leaderboard ``card``.

    Raises ``ValueError`` naming the bad value and the valid choices."""
    if spec in METHODS:
        return METHODS[spec]
    registered = ", ".join(sorted(METHODS))
    module_name, colon, attr = spec.partition(":")
    if not colon or not module_name or not attr:
        raise ValueError(f"unknown method {spec!r}; valid methods: {registered}, or your own as module:ClassName")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ValueError(f"method {spec!r}: cannot import module {module_name!r}: {exc}") from exc
    if not hasattr(module, attr):
        raise ValueError(f"method {spec!r}: module {module_name!r} has no attribute {attr!r}")
    obj = getattr(module, attr)
    if isinstance(obj, type) and issubclass(obj, Method):
        try:
            obj = obj()
        except TypeError as exc:  # abstract methods left, or required constructor arguments
            raise ValueError(f"method {spec!r}: cannot instantiate {attr}: {exc}") from exc
    if not isinstance(obj, Method):
        raise ValueError(f"method {spec!r} is not a slap_bench.harness.method.Method subclass or instance")
    _check_own_method(spec, obj)
    return obj


def method_card(method: Method) -> MethodCard | None:
    """The leaderboard card of ``method``: the registry's, else the method's own."""
    return METHOD_CARDS.get(method.name, method.card)


def _check_own_method(spec: str, method: Method) -> None:
    from slap_bench.leaderboard.schema import SLUG_PATTERN

    name = getattr(method, "name", None)
    if not isinstance(name, str) or not re.match(SLUG_PATTERN, name):
        raise ValueError(f"method {spec!r}: name {name!r} must match {SLUG_PATTERN} (lower-case slug)")
    if name in METHODS:
        raise ValueError(f"method {spec!r} is named {name!r}, a registered method; give it a name of its own")
    card = method.card
    if not isinstance(card, MethodCard):
        raise ValueError(f"method {spec!r} has no leaderboard card: set card = MethodCard(name, display_name, "
                         f"variant, uses) (slap_bench.leaderboard.registry)")
    if card.name != name:
        raise ValueError(f"method {spec!r}: its card is named {card.name!r}, the method {name!r}")
    if not re.match(SLUG_PATTERN, card.variant):
        raise ValueError(f"method {spec!r}: card variant {card.variant!r} must match {SLUG_PATTERN}")
    if set(card.uses) != set(USES_FLAGS) or not all(isinstance(v, bool) for v in card.uses.values()):
        missing, unknown = sorted(set(USES_FLAGS) - set(card.uses)), sorted(set(card.uses) - set(USES_FLAGS))
        raise ValueError(f"method {spec!r}: card uses must give a bool for each of {list(USES_FLAGS)}"
                         f" (missing {missing}, unknown {unknown})")
    violations = uses_violations(card.uses)
    if violations:
        raise ValueError(f"method {spec!r}: card uses are inconsistent: {'; '.join(violations)}")
