"""Episode videos: frames from ``env.render()`` with the running option or shortcut written on them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from slap_bench.abstractions.system import SlapEnv


class VideoRecorder:
    """Collects one frame per env step (plus the first) and writes an MP4 with imageio."""

    def __init__(self, path: Path, fps: int = 10) -> None:
        self.path = path
        self.fps = fps
        self.frames: list[np.ndarray] = []

    def capture(self, env: SlapEnv, label: str) -> None:
        frame = np.asarray(env.render())
        if frame.ndim == 4:
            frame = frame[0]
        image = Image.fromarray(frame.astype(np.uint8))
        draw = ImageDraw.Draw(image)
        draw.rectangle([0, 0, image.width, 14], fill=(0, 0, 0))
        draw.text((3, 2), f"{len(self.frames):3d} {label}", fill=(255, 255, 255))
        self.frames.append(np.asarray(image))

    def save(self) -> Path:
        import imageio.v2 as imageio

        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_name(f".{self.path.stem}.tmp{self.path.suffix}")
        with imageio.get_writer(tmp, fps=self.fps, macro_block_size=1) as writer:
            for frame in self.frames:
                writer.append_data(frame)
        tmp.replace(self.path)
        return self.path
