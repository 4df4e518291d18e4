"""``World``: owns one MuJoCo model + data of a scene, steps it safely and renders it."""

from __future__ import annotations

import os

import mujoco
import numpy as np

from cablesort.errors import SimulationUnstable
from cablesort.sim.camera import CameraSpec, apply_sensor_model
from cablesort.sim.scene import SceneSpec, build_mjspec

__all__ = ["World", "WorldCfg"]

_BAD_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
)


def _ensure_headless_gl() -> None:
    """Use EGL when no display is available, even if ``mujoco`` was imported before cablesort.

    MuJoCo picks its GL backend from ``MUJOCO_GL`` when it is first imported; a user who imported
    ``mujoco`` first on a headless machine would otherwise get GLFW, which cannot open a context.
    """
    from mujoco.rendering.classic import gl_context

    backend = getattr(gl_context.GLContext, "__module__", "")
    if not os.environ.get("DISPLAY") and "glfw" in backend:
        os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
        from mujoco.egl import GLContext

        gl_context.GLContext = GLContext
    _load_triton_before_mesa()


def _load_triton_before_mesa() -> None:
    """Load triton (present with CUDA builds of torch, e.g. the ``[yolo]`` pairing) first.

    Mesa's software GL loads its own LLVM; a triton loaded after it (ultralytics imports
    ``torch._inductor``) segfaults the process. Loaded first, both coexist (0.2 s, only when
    triton is installed).
    """
    import importlib.util

    if importlib.util.find_spec("triton") is not None:
        import triton  # noqa: F401


_ensure_headless_gl()


class WorldCfg:
    """Limits of the stability guard.

    Attributes:
        max_speed: A flex vertex faster than this (m/s) means a blow-up.
        max_extent: A vertex farther than this from the origin (m) means a blow-up.
    """

    max_speed: float = 20.0
    max_extent: float = 5.0


class World:
    """One simulated scene.

    Args:
        scene: The scene to build.
        cfg: Stability-guard limits.
        model: An already compiled model to use instead of building ``scene`` (for tests and for
            models that add more than the scene); flex ``i`` must be cable ``i``.
        robot: A :class:`cablesort.sim.robot.RobotCfg`: add the two arms (in their home pose).
    """

    def __init__(
        self,
        scene: SceneSpec,
        cfg: WorldCfg | None = None,
        model: mujoco.MjModel | None = None,
        robot: object | None = None,
    ) -> None:
        self.scene = scene
        self.cfg = cfg or WorldCfg()
        self.robot = robot
        self.model = model if model is not None else build_mjspec(scene, robot).compile()
        self.data = mujoco.MjData(self.model)
        if robot is not None:
            from cablesort.sim.robot import set_home

            set_home(self.model, self.data, robot)
        mujoco.mj_forward(self.model, self.data)
        self._renderer: mujoco.Renderer | None = None
        self._small: dict[tuple[int, int], mujoco.Renderer] = {}  # other sizes (videos)
        self._frame = 0
        self._vert_slices = [
            slice(int(a), int(a + n))
            for a, n in zip(self.model.flex_vertadr, self.model.flex_vertnum, strict=True)
        ]
        self._warn_base = [int(self.data.warning[w].number) for w in _BAD_WARNINGS]

    # --- state ---------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Simulated time, s."""
        return float(self.data.time)

    @property
    def n_cables(self) -> int:
        """Number of cables (flexes)."""
        return len(self._vert_slices)

    def cable_vertices(self, i: int) -> np.ndarray:
        """(n_i, 3) world positions of cable ``i``'s rod vertices, m (a copy)."""
        return self.data.flexvert_xpos[self._vert_slices[i]].copy()

    def all_vertices(self) -> np.ndarray:
        """(sum n_i, 3) positions of every cable vertex, m (a copy)."""
        return self.data.flexvert_xpos.copy()

    # --- stepping ------------------------------------------------------------------------
    def check(self, prev: np.ndarray | None = None, dt: float | None = None) -> None:
        """Raise :class:`SimulationUnstable` if the current state is not physical.

        Args:
            prev: Vertex positions one interval ago, to check speeds.
            dt: That interval, s.
        """
        d = self.data
        for w, base in zip(_BAD_WARNINGS, self._warn_base, strict=True):
            if int(d.warning[w].number) > base:
                raise SimulationUnstable(f"MuJoCo warning {mujoco.mjtWarning(w).name}", self.time)
        if not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()):
            raise SimulationUnstable("NaN or Inf in the state", self.time)
        verts = d.flexvert_xpos
        if len(verts) and np.abs(verts).max() > self.cfg.max_extent:
            raise SimulationUnstable("a cable vertex left the workspace", self.time)
        if prev is not None and dt and len(verts):
            speed = np.linalg.norm(verts - prev, axis=1).max() / dt
            if speed > self.cfg.max_speed:
                raise SimulationUnstable(f"vertex speed {speed:.1f} m/s", self.time)

    def step(self, n: int = 1) -> None:
        """Advance ``n`` physics steps, checking stability after each.

        Raises:
            SimulationUnstable: on NaN/Inf, a MuJoCo bad-state warning (MuJoCo would silently
                reset the state), a vertex leaving the workspace, or a speed blow-up.
        """
        m, d = self.model, self.data
        for _ in range(int(n)):
            prev = d.flexvert_xpos.copy()
            mujoco.mj_step(m, d)
            self.check(prev, m.opt.timestep)

    def settle(
        self,
        max_time: float = 2.0,
        min_time: float = 0.2,
        speed_tol: float = 0.002,
        window: float = 0.1,
    ) -> bool:
        """Step until every cable vertex is slower than ``speed_tol`` over ``window`` seconds.

        Args:
            max_time: Give up after this much simulated time, s.
            min_time: Never stop before this, s.
            speed_tol: Rest threshold on the mean vertex speed over the window, m/s.
            window: Length of the rest window, s.

        Returns:
            True if the scene came to rest within ``max_time``.
        """
        dt = self.model.opt.timestep
        k = max(1, int(round(window / dt)))
        t0 = self.time
        while self.time - t0 < max_time - 1e-9:
            start = self.data.flexvert_xpos.copy()
            self.step(k)
            moved = np.linalg.norm(self.data.flexvert_xpos - start, axis=1).max()
            if self.time - t0 >= min_time - 1e-9 and moved / (k * dt) < speed_tol:
                return True
        return False

    # --- camera ---------------------------------------------------------------------------
    @property
    def camera(self) -> CameraSpec:
        """The scene's calibrated camera."""
        return self.scene.camera

    @property
    def K(self) -> np.ndarray:
        """(3, 3) camera intrinsics (OpenCV convention)."""
        return self.camera.K

    @property
    def T_world_cam(self) -> np.ndarray:
        """(4, 4) camera → world transform (OpenCV camera frame)."""
        return self.camera.T_world_cam

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World points → (uv (N, 2) px, depth (N,) m); see :meth:`CameraSpec.project`."""
        return self.camera.project(points)

    # --- rendering -------------------------------------------------------------------------
    def _render(
        self, camera: str | mujoco.MjvCamera, mode: str, size: tuple[int, int] | None = None
    ) -> np.ndarray:
        self.check()
        cam = self.camera
        if size is not None and tuple(size) != (int(cam.height), int(cam.width)):
            if tuple(size) not in self._small:
                _ensure_headless_gl()
                small = mujoco.Renderer(self.model, *size)
                # video frames: no table reflection or shadows (5x cheaper on a CPU renderer);
                # observations (the camera's own size) keep both
                small.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
                small.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
                self._small[tuple(size)] = small
            r = self._small[tuple(size)]
        else:
            if self._renderer is None:
                _ensure_headless_gl()
                self._renderer = mujoco.Renderer(self.model, int(cam.height), int(cam.width))
            r = self._renderer
        if mode == "seg":
            r.enable_segmentation_rendering()
        elif mode == "depth":
            r.enable_depth_rendering()
        try:
            r.update_scene(self.data, camera)
            return r.render().copy()
        finally:
            r.disable_segmentation_rendering()
            r.disable_depth_rendering()

    def render_rgb(
        self, camera: str = "rgb", sensor: bool = True, size: tuple[int, int] | None = None
    ) -> np.ndarray:
        """(H, W, 3) uint8 image from the scene camera.

        Args:
            camera: Camera name in the model.
            sensor: Apply the camera's exposure, gamma and noise (seeded by scene seed and
                the count of sensor frames, so reruns are identical; a render without the
                sensor model, e.g. a video frame, does not count).
            size: (H, W) of the image (default: the camera's); for videos: another size is
                drawn without reflections and shadows.
        """
        rgb = self._render(camera, "rgb", size)
        if sensor:
            self._frame += 1
            rng = np.random.default_rng([max(self.scene.seed, 0), self._frame])
            rgb = apply_sensor_model(rgb, self.camera, rng)
        return rgb

    def render_view(
        self,
        lookat: tuple[float, float, float] = (0.0, 0.15, 0.0),
        distance: float = 1.1,
        azimuth: float = 90.0,
        elevation: float = -60.0,
        size: tuple[int, int] | None = None,
    ) -> np.ndarray:
        """(H, W, 3) uint8 image from a free viewing camera (no sensor model), for figures and
        videos: the pile, the target region and the arms at once by default.

        Args:
            lookat: Point looked at, m.
            distance: Camera distance from it, m.
            azimuth: Degrees about the vertical (90: looking along +y).
            elevation: Degrees (negative: from above).
            size: (H, W) of the image (default: the scene camera's; another size is drawn
                without reflections and shadows).
        """
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = lookat
        cam.distance, cam.azimuth, cam.elevation = distance, azimuth, elevation
        return self._render(cam, "rgb", size)

    def render_depth(self, camera: str = "rgb") -> np.ndarray:
        """(H, W) float32 depth along the optical axis, m."""
        return self._render(camera, "depth").astype(np.float32)

    def render_segmentation(self, camera: str = "rgb") -> np.ndarray:
        """(H, W) int32 cable index per pixel (flex id), -1 where no cable is seen."""
        seg = self._render(camera, "seg")
        objid, objtype = seg[..., 0], seg[..., 1]
        out = np.full(objid.shape, -1, np.int32)
        is_flex = objtype == int(mujoco.mjtObj.mjOBJ_FLEX)
        out[is_flex] = objid[is_flex]
        return out

    def close(self) -> None:
        """Free the renderer (GL context)."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        for r in self._small.values():
            r.close()
        self._small.clear()

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
