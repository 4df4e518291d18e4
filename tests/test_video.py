"""Episode videos stream to disk at their own size, and never change what the robot sees."""

from __future__ import annotations

import numpy as np
import pytest

from cablesort.video import VideoRecorder


class _FakeWorld:
    time = 0.0

    def render_rgb(self, sensor=True, size=(480, 640)):
        return np.full((*size, 3), 80, np.uint8)

    def render_view(self, size=(480, 640)):
        return np.full((*size, 3), 160, np.uint8)


def test_frames_stream_to_an_mp4_at_the_sampled_rate(tmp_path):
    import imageio.v2 as imageio

    w = _FakeWorld()
    rec = VideoRecorder(tmp_path / "e.mp4", fps=2.0, speed=4.0, size=(120, 160))
    for k in range(21):  # 2 simulated seconds at 10 ms ticks
        w.time = 0.1 * k
        rec(w)
    assert rec.n_frames == 5  # t = 0, 0.5, 1.0, 1.5, 2.0
    assert rec.close() == tmp_path / "e.mp4"
    reader = imageio.get_reader(tmp_path / "e.mp4")
    frames = [f for f in reader]
    assert len(frames) == 5 and frames[0].shape == (120, 320, 3)
    assert reader.get_meta_data()["fps"] == pytest.approx(8.0)


def test_no_frame_no_file(tmp_path):
    assert VideoRecorder(tmp_path / "e.mp4").close() is None
    assert not (tmp_path / "e.mp4").exists()


def test_video_frames_do_not_change_the_camera_noise_of_later_observations():
    from cablesort.sim.scene import sample_scene
    from cablesort.sim.world import World

    scene = sample_scene(3)
    with World(scene) as a, World(scene) as b:
        plain = a.render_rgb()
        b.render_rgb(sensor=False, size=(120, 160))  # a video frame in between
        b.render_view(size=(120, 160))
        assert np.array_equal(b.render_rgb(), plain)
