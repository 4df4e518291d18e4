"""The perception-to-action error model: seeded, zero under ``none``, and applied to the plan."""

from __future__ import annotations

import numpy as np
import pytest

from cablesort.error_model import ERROR_PRESETS, ErrorDraw, draw_errors, error_preset
from cablesort.errors import SpecError
from cablesort.sim import CameraSpec, look_at


def _camera() -> CameraSpec:
    eye = np.array([0.0, 0.0, 0.6])
    return CameraSpec(width=640, height=480, fovy=50, pos=eye, R=look_at(eye, np.zeros(3), 0.0))


def test_draws_are_seeded_and_zero_without_errors():
    real = error_preset("realistic")
    a, b, c = draw_errors(real, 7), draw_errors(real, 7), draw_errors(real, 8)
    assert a.to_dict() == b.to_dict() and a.to_dict() != c.to_dict()
    assert 0 < np.abs(a.cam_pos).max() < 0.01 and a.focal_scale != 1.0
    assert set(a.tcp) == {"left", "right"} and not np.allclose(a.tcp["left"], a.tcp["right"])
    z = draw_errors(error_preset("none"), 7)
    assert not np.any(z.cam_pos) and not np.any(z.tcp["left"]) and z.focal_scale == 1.0
    assert error_preset("none").ft.force_noise == 0 and ERROR_PRESETS["realistic"].ft_force == 0.1
    with pytest.raises(SpecError, match=r"^--errors: unknown preset 'exact'; one of \['none'"):
        error_preset("exact")


def test_believed_calibration_moves_the_lifted_points_as_the_error_says():
    cam = _camera()
    uv = np.array([[320.0, 240.0], [100.0, 400.0]])
    zero = draw_errors(error_preset("none"), 3).believed_calibration(cam.K, cam.T_world_cam, 0.0)
    np.testing.assert_allclose(zero.K, cam.K)
    np.testing.assert_allclose(zero.T_world_cam, cam.T_world_cam)
    truth = zero.lift(uv, 0.004)
    none3, two = np.zeros(3), np.zeros(2)
    shift = ErrorDraw(np.array([0.002, 0, 0]), none3, 1.0, two, 0.0, {})  # camera 2 mm along x
    moved = shift.believed_calibration(cam.K, cam.T_world_cam, 0.0).lift(uv, 0.004)
    np.testing.assert_allclose(moved - truth, [[0.002, 0, 0]] * 2, atol=1e-12)
    table = ErrorDraw(none3, none3, 1.0, two, 0.0015, {})  # believed table 1.5 mm high
    lifted = table.believed_calibration(cam.K, cam.T_world_cam, 0.0).lift(uv, 0.004)
    np.testing.assert_allclose(lifted[:, 2], 0.0055)
    pp = ErrorDraw(none3, none3, 1.0, np.array([1.0, 0.0]), 0.0, {})  # principal point +1 px
    px = pp.believed_calibration(cam.K, cam.T_world_cam, 0.0).lift(uv[:1], 0.0)
    depth = 0.6
    assert px[0, 0] - truth[0, 0] == pytest.approx(-depth / cam.K[0, 0], rel=0.02)
