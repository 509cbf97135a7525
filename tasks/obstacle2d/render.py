"""Numpy/PIL renderer for ``SlapObstacle2D-v1`` (no pygame, no display needed).

The image shows the whole physical world between the walls, ``x in [WALL_INNER_MIN, WALL_INNER_MAX] =
[-0.1, 1.1]`` and ``y in [FLOOR_Y, CEILING_Y] = [0, 1.1]`` (box centres lie in ``[0, 1]^2``, bodies reach
0.1 further), with a margin of ``MARGIN`` world units on every side so that the floor, walls and ceiling
are visible as dark bands. The image is square: the band above the ceiling is 0.1 taller than the others.
y points up in the world and down in the image.
"""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw

from slap_bench.tasks.obstacle2d.env import (
    BLOCK_OFFSET,
    BLOCK_SIZE,
    BLOCK_STRIDE,
    CEILING_Y,
    FLOOR_Y,
    GRIPPER_SIZE,
    GRIPPER_X_IDX,
    GRIPPER_Y_IDX,
    HELD_IDX,
    TARGET_REGION_CENTER_X,
    TARGET_REGION_WIDTH,
    WALL_INNER_MAX,
    WALL_INNER_MIN,
)

MARGIN = 0.04  # world units of wall drawn outside the physical world on each side
VIEW_X_MIN = WALL_INNER_MIN - MARGIN
VIEW_X_MAX = WALL_INNER_MAX + MARGIN
VIEW_Y_MIN = FLOOR_Y - MARGIN
VIEW_Y_MAX = VIEW_Y_MIN + (VIEW_X_MAX - VIEW_X_MIN)  # square view, reaches above CEILING_Y + MARGIN

BACKGROUND_COLOR = (245, 245, 240)
WALL_COLOR = (90, 90, 90)
REGION_COLOR = (255, 200, 0)
REGION_TINT_COLOR = (255, 243, 200)
TARGET_COLOR = (0, 170, 0)
OBSTACLE_COLOR = (210, 40, 40)
DISTRACTOR_COLOR = (150, 150, 150)
GRIPPER_COLOR = (60, 110, 230)
GRIPPER_OUTLINE_COLOR = (150, 180, 255)
GRIPPER_HOLDING_OUTLINE_COLOR = (10, 20, 90)
BLOCK_OUTLINE_COLOR = (40, 40, 40)


class _Canvas:
    """World-to-pixel mapping for a square image of side ``size``."""

    def __init__(self, size: int) -> None:
        self.size = size
        self.x_lo = VIEW_X_MIN
        self.y_lo = VIEW_Y_MIN
        self.scale = size / (VIEW_X_MAX - VIEW_X_MIN)
        self.image = Image.new("RGB", (size, size), BACKGROUND_COLOR)
        self.draw = ImageDraw.Draw(self.image)

    def to_px(self, x: float, y: float) -> tuple[float, float]:
        """Pixel coordinates of world point ``(x, y)``."""
        return (x - self.x_lo) * self.scale, self.size - (y - self.y_lo) * self.scale

    def rect(
        self,
        x0: float,
        y0: float,
        x1: float,
        y1: float,
        fill: tuple[int, int, int],
        outline: tuple[int, int, int] | None = None,
        width: int = 1,
    ) -> None:
        """Fill the world rectangle ``[x0, x1] x [y0, y1]``."""
        px0, py1 = self.to_px(x0, y0)
        px1, py0 = self.to_px(x1, y1)
        self.draw.rectangle(
            [round(px0), round(py0), round(px1) - 1, round(py1) - 1], fill=fill, outline=outline, width=width
        )

    def box(self, cx: float, cy: float, side: float, **kwargs) -> None:
        """Fill the square of side ``side`` centred at ``(cx, cy)``."""
        h = side / 2.0
        self.rect(cx - h, cy - h, cx + h, cy + h, **kwargs)


def render_state(state: np.ndarray, num_obstacles: int, num_distractors: int, size: int = 256) -> np.ndarray:
    """Draw one env.

    Args:
        state: (state_dim,) float64 state vector of one env.
        num_obstacles: number of obstacle blocks (block indices 1..num_obstacles).
        num_distractors: number of distractor blocks (the rest).
        size: image side in pixels.

    Returns:
        (size, size, 3) uint8 RGB image.
    """
    c = _Canvas(size)
    x0, x1, y0, y1 = VIEW_X_MIN, VIEW_X_MAX, VIEW_Y_MIN, VIEW_Y_MAX
    region_lo = TARGET_REGION_CENTER_X - TARGET_REGION_WIDTH / 2.0
    region_hi = TARGET_REGION_CENTER_X + TARGET_REGION_WIDTH / 2.0

    c.rect(region_lo, FLOOR_Y, region_hi, CEILING_Y, fill=REGION_TINT_COLOR)  # faint column above the region
    c.rect(x0, y0, x1, FLOOR_Y, fill=WALL_COLOR)  # floor
    c.rect(x0, CEILING_Y, x1, y1, fill=WALL_COLOR)  # ceiling
    c.rect(x0, y0, WALL_INNER_MIN, y1, fill=WALL_COLOR)  # left wall
    c.rect(WALL_INNER_MAX, y0, x1, y1, fill=WALL_COLOR)  # right wall
    c.rect(region_lo, y0, region_hi, FLOOR_Y, fill=REGION_COLOR)  # target region on the floor

    num_blocks = 1 + num_obstacles + num_distractors
    for i in range(num_blocks):
        k = BLOCK_OFFSET + BLOCK_STRIDE * i
        if i == 0:
            color = TARGET_COLOR
        elif i <= num_obstacles:
            color = OBSTACLE_COLOR
        else:
            color = DISTRACTOR_COLOR
        c.box(float(state[k]), float(state[k + 1]), BLOCK_SIZE, fill=color, outline=BLOCK_OUTLINE_COLOR)

    holding = state[HELD_IDX] >= 0
    outline = GRIPPER_HOLDING_OUTLINE_COLOR if holding else GRIPPER_OUTLINE_COLOR
    width = max(1, size // 64) * (2 if holding else 1)
    c.box(
        float(state[GRIPPER_X_IDX]),
        float(state[GRIPPER_Y_IDX]),
        GRIPPER_SIZE,
        fill=GRIPPER_COLOR,
        outline=outline,
        width=width,
    )
    return np.asarray(c.image, dtype=np.uint8)
