"""Episode videos: the scene camera and an overview side by side, the current step written on
each frame, sampled at a fixed rate of simulated time and streamed to an MP4 as they come
(imageio + ffmpeg), so a long episode never holds its frames in memory."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from cablesort.errors import OutputError

__all__ = ["VideoRecorder"]


class VideoRecorder:
    """Streams frames of a world to an MP4 while it runs.

    Args:
        path: The MP4 file (opened at the first frame).
        fps: Frames per second of simulated time.
        speed: Playback speed-up: the file plays at ``fps * speed`` frames per second.
        size: (H, W) of each of the two views, px (the frame is H × 2W).
        caption: The text written on each frame (updated by the caller as the episode goes).
    """

    def __init__(
        self,
        path: str | Path,
        fps: float = 2.0,
        speed: float = 4.0,
        size: tuple[int, int] = (240, 320),
    ) -> None:
        if fps <= 0 or speed <= 0:
            raise ValueError(f"fps and speed must be > 0, got {fps}, {speed}")
        self.path = Path(path)
        self.fps, self.speed, self.size = fps, speed, size
        self.caption = ""
        self.n_frames = 0
        self._next = 0.0
        self._writer: Any = None

    def __call__(self, world: Any) -> None:
        """A :attr:`DualArm.on_tick` hook: grab a frame when its time has come."""
        if world.time + 1e-9 < self._next:
            return
        self._next = world.time + 1.0 / self.fps
        self.grab(world)

    def grab(self, world: Any) -> None:
        """Add one frame now: scene camera | overview, with the caption and the time.

        Raises:
            OutputError: the file cannot be opened or written.
        """
        from cablesort.viz import put_title

        cam = world.render_rgb(sensor=False, size=self.size)
        view = world.render_view(size=self.size)
        frame = np.concatenate([cam, view], axis=1)
        put_title(frame, f"t={world.time:5.1f} s  {self.caption}", scale=0.4)
        try:
            if self._writer is None:
                import imageio.v2 as imageio

                self._writer = imageio.get_writer(
                    self.path,
                    fps=self.fps * self.speed,
                    codec="libx264",
                    quality=6,
                    macro_block_size=8,
                )
            self._writer.append_data(frame)
        except (OSError, RuntimeError) as e:
            raise OutputError(f"{self.path}: cannot write the video ({e})") from e
        self.n_frames += 1

    def close(self) -> Path | None:
        """Finish the file; its path, or None if no frame came."""
        if self._writer is None:
            return None
        try:
            self._writer.close()
        except (OSError, RuntimeError) as e:
            raise OutputError(f"{self.path}: cannot write the video ({e})") from e
        self._writer = None
        return self.path
