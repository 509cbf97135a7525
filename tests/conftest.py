"""Shared fixtures: the Obstacle 2D system and its training data are cheap but reused by several files."""

from __future__ import annotations

import pytest

from slap_bench.shortcuts.candidates import CollectedData, collect_candidates
from slap_bench.tasks.obstacle2d.system import Obstacle2DSystem


@pytest.fixture(scope="session")
def o2d_system() -> Obstacle2DSystem:
    return Obstacle2DSystem()


@pytest.fixture(scope="session")
def o2d_system2() -> Obstacle2DSystem:
    return Obstacle2DSystem(num_obstacles=2)


@pytest.fixture(scope="session")
def collected(o2d_system: Obstacle2DSystem) -> CollectedData:
    return collect_candidates(o2d_system, [0, 1], t_eval=50)
