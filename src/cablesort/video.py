"""Episode videos: the scene camera and an overview side by side, the current step written on
each frame, sampled at a fixed rate of simulated time and written as MP4 (imageio + ffmpeg)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from cablesort.errors import OutputError

__all__ = ["VideoRecorder"]


class VideoRecorder:
    """Collects frames from a world while it runs; :meth:`write` encodes them.

    Args:
        fps: Frames per second of simulated time (also the playback rate: real time).
        caption: The text written on each frame (updated by the caller as the episode goes).
    """

    def __init__(self, fps: float = 5.0) -> None:
        self.fps = fps
        self.caption = ""
        self.frames: list[np.ndarray] = []
        self._next = 0.0

    def __call__(self, world: Any) -> None:
        """A :attr:`DualArm.on_tick` hook: grab a frame when its time has come."""
        if world.time + 1e-9 < self._next:
            return
        self._next = world.time + 1.0 / self.fps
        self.grab(world)

    def grab(self, world: Any) -> None:
        """Add one frame now: scene camera | overview, with the caption and the time."""
        from cablesort.viz import put_title

        cam = world.render_rgb(sensor=False)
        view = world.render_view()
        if view.shape[0] != cam.shape[0]:
            import cv2

            view = cv2.resize(
                view, (int(view.shape[1] * cam.shape[0] / view.shape[0]), cam.shape[0])
            )
        frame = np.concatenate([cam, view], axis=1)
        put_title(frame, f"t={world.time:5.1f} s  {self.caption}", scale=0.6)
        self.frames.append(frame)

    def write(self, path: str | Path) -> Path | None:
        """Encode the frames as H.264 MP4; None if there are none.

        Raises:
            OutputError: the file cannot be written.
        """
        if not self.frames:
            return None
        import imageio.v2 as imageio

        p = Path(path)
        try:
            with imageio.get_writer(
                p, fps=self.fps, codec="libx264", quality=6, macro_block_size=8
            ) as w:
                for f in self.frames:
                    w.append_data(f)
        except (OSError, RuntimeError) as e:
            raise OutputError(f"{p}: cannot write the video ({e})") from e
        return p
