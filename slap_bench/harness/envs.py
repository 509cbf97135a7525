"""Environment registry: harness name -> system factory (picklable, for worker processes)."""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from slap_bench.abstractions.system import System


@dataclass(frozen=True)
class EnvSpec:
    name: str
    env_id: str
    make_system: Callable[..., System]
    default_kwargs: dict[str, Any]

    def system_factory(self, **overrides: Any) -> Callable[[], System]:
        return functools.partial(self.make_system, **{**self.default_kwargs, **overrides})


def _obstacle2d(**kwargs: Any) -> System:
    from slap_bench.tasks.obstacle2d.system import Obstacle2DSystem

    return Obstacle2DSystem(**kwargs)


def _obstacle_tower(**kwargs: Any) -> System:
    from slap_bench.tasks.obstacle_tower.system import ObstacleTowerSystem

    return ObstacleTowerSystem(**kwargs)


def _cluttered_drawer(**kwargs: Any) -> System:
    from slap_bench.tasks.cluttered_drawer.system import ClutteredDrawerSystem

    return ClutteredDrawerSystem(**kwargs)


ENVS: dict[str, EnvSpec] = {
    "obstacle2d": EnvSpec("obstacle2d", "SlapObstacle2D-v1", _obstacle2d, {}),
    "obstacle_tower": EnvSpec("obstacle_tower", "SlapObstacleTower-v1", _obstacle_tower, {}),
    "cluttered_drawer": EnvSpec("cluttered_drawer", "SlapClutteredDrawer-v1", _cluttered_drawer, {}),
}


def _cleanup_table(**kwargs: Any) -> System:
    from slap_bench.tasks.cleanup_table.system import CleanupTableSystem

    return CleanupTableSystem(**kwargs)


ENVS["cleanup_table"] = EnvSpec("cleanup_table", "SlapCleanupTable-v1", _cleanup_table, {})
