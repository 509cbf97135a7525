"""Helper shared by the ManiSkill task tests: arm joint positions that put the gripper at a chosen point."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from slap_bench.tasks.panda import ik
from slap_bench.tasks.panda.env import ROBOT_BASE


def top_down_joints(pos: Sequence[float], yaw: float = 0.0, iterations: int = 100) -> np.ndarray:
    """The 7 arm joint positions, shape ``(7,)``, that put the TCP at world point ``pos`` pointing down with
    ``yaw`` (IK from the rest pose; the test fails if IK does not converge)."""
    q0 = torch.tensor([ik.Q_REST], dtype=torch.float64)
    goal = torch.tensor(np.array([pos], dtype=np.float64) - np.asarray(ROBOT_BASE, dtype=np.float64))
    rot = ik.top_down_rotation(torch.tensor([yaw], dtype=torch.float64))
    q, ok = ik.solve_ik(q0, goal, rot, iterations=iterations)
    assert bool(ok[0]), f"no IK solution with the TCP at {pos}"
    return q[0].numpy()
