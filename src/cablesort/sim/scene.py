"""Stacked-cable scenes: a seeded :class:`SceneSpec` and its MuJoCo model (``mujoco.MjSpec``).

Physics choices (MuJoCo 4, measured on this project's scenes; see docs/physics.md):

- ``integrator="discrete"``: the only implicit integrator that supports 1D rod elasticity.
- ``solver="Newton"``, ``tolerance=1e-6``: with ``impratio=100`` CG needs many more iterations;
  Newton is ~25 % cheaper per step on 5-rod piles (measured 1.34 vs 1.75 ms per 2 ms step),
  and 1e-6 instead of 1e-8 changes no settled state measurably while saving another ~5 %.
- ``cone="elliptic"``, ``impratio=1000``: frictional contacts behave as Coulomb friction. With
  ``impratio=1`` piles creep at ~0.5 mm/s for seconds (soft friction); at 100 they settle to
  < 0.1 mm/s. A cable pinched in a gripper creeps too: pulled along its axis out of a 40 N
  grip it slid from 39 N (2 N/s ramp) at 100 and at 54 N at 1000, against the Coulomb limit
  2 mu F = 56 N (``tests/test_gripper.py``). Settled piles differ by < 0.2 mm between 100 and
  1000, at the same cost per step. (MuJoCo's noslip solver, the other remedy, is not available
  with the discrete integrator and flexes.)
- ``condim=6`` with rolling/torsional friction on rods and table: without it a rod rolls forever.
- Edge equality ``solref="0.002 1"``: rods stretch ~0.01 % instead of 3-4 %.
- Contact ``solref="-300000 -1095"`` (direct stiffness, critically damped) on rods and table:
  MuJoCo's contact softness is an acceleration-level spring, so light rod vertices loaded by a
  stiff cable above sink deep. With the default ``0.02 1`` settled piles showed up to 2 mm
  rod-table and 7 mm rod-rod penetration; with the ``0.004 1`` limit of the time-constant form
  still 2 mm; with this direct stiffness at most 0.4 mm, at the same cost per step.
- ``timestep=0.002`` s: stable for the whole stiffness range sampled here.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np

from cablesort.errors import SpecError
from cablesort.sim.appearance import (
    LightSpec,
    TableSpec,
    sample_busy_table,
    sample_lights,
    sample_table,
    table_texture,
)
from cablesort.sim.cable import CONTACT_PRIORITY, CableCfg, CableSpec, cable_mjcf, sample_cable
from cablesort.sim.camera import CameraSpec, look_at
from cablesort.sim.distractors import DistractorSpec, add_distractors, sample_distractors

__all__ = [
    "SCENE_PRESETS",
    "scene_preset",
    "SimCfg",
    "SceneCfg",
    "SceneSpec",
    "sample_scene",
    "build_mjspec",
    "CABLE_PREFIX",
]

CABLE_PREFIX = "cable"
MAX_CABLES = 12


@dataclass(frozen=True)
class SimCfg:
    """Solver settings (see the module docstring for why each value)."""

    timestep: float = 0.002
    solver: str = "Newton"
    tolerance: float = 1e-6
    impratio: float = 1000.0
    rolling_friction: tuple[float, float] = (0.005, 0.001)
    rod_damping: float = 0.002
    contact_solref: tuple[float, float] = (-300000.0, -1095.0)
    edge_solref: tuple[float, float] = (0.002, 1.0)
    edge_solimp: tuple[float, float, float] | None = (0.9999, 0.99999, 0.001)
    """The rods' edge (length) equality. With MuJoCo's default ``solimp`` (0.9, 0.95, 0.001)
    the edge constraint is soft: a pinned 0.5 m rod pulled with 20 N stretched 8.9 %, a held
    cable pulled apart by two arms 6 % at 27 N. An impedance of 0.9999..0.99999 makes it
    inextensible (0.07 % and 0.05 %, ``tests/test_cable_stretch.py``) at the same cost per
    step; None restores MuJoCo's default (the behaviour before v0.7)."""

    def validate(self, name: str = "sim") -> None:
        """Raise :class:`SpecError` naming the first impossible field."""
        if not 0 < self.timestep <= 0.05:
            raise SpecError(f"{name}.timestep", f"must be in (0, 0.05] s, got {self.timestep!r}")
        if self.solver not in ("CG", "Newton"):
            raise SpecError(f"{name}.solver", f"must be 'CG' or 'Newton', got {self.solver!r}")
        if self.impratio < 1:
            raise SpecError(f"{name}.impratio", f"must be >= 1, got {self.impratio!r}")


@dataclass(frozen=True)
class SceneCfg:
    """Randomisation ranges of a scene (training and benchmarks use the same ranges).

    Attributes:
        n_cables: Inclusive range of the number of cables.
        cable: Per-cable ranges.
        pile_radius: Cable centroids are drawn uniformly in a disc of this radius, m.
        table_size: Half-extents of the table top, m.
        cam_height: Camera height range above the table, m.
        cam_tilt: Max angle of the optical axis from vertical, degrees.
        cam_yaw: Max image rotation about the optical axis, degrees.
        fovy: Vertical field of view range, degrees.
        width: Image width, px.
        height: Image height, px.
        exposure: Sensor gain range.
        gamma: Sensor gamma range.
        noise_std: Pixel noise std range, 8-bit levels.
        drop_gap: Vertical clearance between stacked rest shapes before settling, m.
        same_colour_prob: Probability that two cables of a scene (or all of them) share one
            jacket colour (black, white, grey or any hue; a little shade jitter each).
            0 in the classic scenes.
        distractors: Inclusive range of the number of non-cable objects on the table (boxes,
            keyboard-like slabs, printed papers, rolls; :mod:`cablesort.sim.distractors`).
        busy_table_prob: Probability of a busy table top instead (paint splatter, tiles with
            grout, printed text, photo-like noise; :data:`cablesort.sim.appearance.BUSY_KINDS`).
        wide_camera_prob: Probability that the camera's height and tilt are drawn from
            ``wide_cam_height`` and ``wide_cam_tilt`` instead (closer and farther, more oblique).
        wide_cam_height: Height range of such a camera, m.
        wide_cam_tilt: Max tilt of such a camera, degrees.
        sizes: Image sizes (width, height) px to draw from, one per scene (portrait and 16:9
            as well as 4:3); empty: always ``width`` x ``height``.
    """

    n_cables: tuple[int, int] = (2, 5)
    cable: CableCfg = field(default_factory=CableCfg)
    pile_radius: float = 0.08
    table_size: tuple[float, float] = (0.8, 0.6)
    cam_height: tuple[float, float] = (0.55, 0.75)
    cam_tilt: float = 8.0
    cam_yaw: float = 10.0
    fovy: tuple[float, float] = (45.0, 55.0)
    width: int = 640
    height: int = 480
    exposure: tuple[float, float] = (0.75, 1.25)
    gamma: tuple[float, float] = (0.85, 1.2)
    noise_std: tuple[float, float] = (0.0, 5.0)
    drop_gap: float = 0.003
    same_colour_prob: float = 0.0
    distractors: tuple[int, int] = (0, 0)
    busy_table_prob: float = 0.0
    wide_camera_prob: float = 0.0
    wide_cam_height: tuple[float, float] = (0.3, 1.0)
    wide_cam_tilt: float = 20.0
    sizes: tuple[tuple[int, int], ...] = ()


SCENE_PRESETS: dict[str, SceneCfg] = {
    "classic": SceneCfg(),
    "rich": SceneCfg(
        cable=CableCfg(loop_prob=0.3),
        same_colour_prob=0.3,
        distractors=(0, 4),
        busy_table_prob=0.35,
        wide_camera_prob=0.5,
        sizes=((640, 480), (480, 640), (640, 360)),
    ),
    "loops": SceneCfg(cable=CableCfg(loop_prob=0.4), same_colour_prob=0.3),
}
"""Scene distributions. ``classic``: every benchmark and the shipped models' training data.
``rich`` adds what real piles have and ``classic`` lacks: cables that cross themselves through
a loop (30 % of cables), scenes where two or all cables share a colour (30 %), 0-4 objects on
the table that are not cables, busy table tops (35 %), cameras 0.3-1.0 m high tilted up to 20°
(50 %) and portrait and 16:9 images as well as 4:3 (one in three each). At 640 px wide the
scene sizes give cables 5-11 px wide (classic) and up to about 25 px (rich's closest cameras).
All of these draw from their own random stream, so ``rich`` leaves a scene's cables, colours,
table and lights as ``classic`` draws them wherever its kinds add nothing. ``loops`` is
``classic`` with only the two kinds of a plain table's pile: self-crossing loops (40 % of
cables) and shared colours (30 % of scenes); its tables, cameras and image size are
``classic``'s, so a model can learn them without the busy tops and objects that cost
``classic`` its foreground when ``rich`` was in the mix."""


@dataclass(frozen=True)
class SceneSpec:
    """Everything needed to build one scene, fully determined by ``sample_scene(seed)``.

    Attributes:
        seed: The seed it was sampled from (-1 for hand-made specs).
        cables: The cables, bottom of the stack first.
        table: Table top appearance and friction.
        camera: The calibrated camera.
        lights: Scene lights.
        sim: Solver settings.
        pile_centre: (2,) centre of the pile region, m.
        pile_radius: Radius of the pile region, m.
        target_region: (xmin, ymin, xmax, ymax) of the region sorted cables go to, m.
    """

    seed: int
    cables: tuple[CableSpec, ...]
    table: TableSpec = field(default_factory=TableSpec)
    camera: CameraSpec = field(default_factory=CameraSpec)
    lights: tuple[LightSpec, ...] = (LightSpec((0.3, -0.3, 1.5), (-0.2, 0.2, -1.0), 0.6, True),)
    sim: SimCfg = field(default_factory=SimCfg)
    pile_centre: tuple[float, float] = (0.0, 0.0)
    pile_radius: float = 0.08
    target_region: tuple[float, float, float, float] = (-0.45, 0.25, 0.45, 0.42)
    distractors: tuple[DistractorSpec, ...] = ()

    @property
    def n_cables(self) -> int:
        """Number of cables."""
        return len(self.cables)

    def validate(self) -> None:
        """Raise :class:`SpecError` naming the first impossible field."""
        if len(self.cables) < 1:
            raise SpecError("cables", f"need at least 1 cable, got {len(self.cables)}")
        if len(self.cables) > MAX_CABLES:
            raise SpecError("cables", f"at most {MAX_CABLES} cables, got {len(self.cables)}")
        for i, c in enumerate(self.cables):
            c.validate(f"cables[{i}]")
        self.table.validate()
        self.camera.validate()
        self.sim.validate()
        if not self.lights:
            raise SpecError("lights", "need at least 1 light")
        for i, c in enumerate(self.cables):
            if (
                np.abs(c.points[:, 0]).max() > self.table.size[0]
                or np.abs(c.points[:, 1]).max() > self.table.size[1]
            ):
                raise SpecError(f"cables[{i}].points", "rest shape leaves the table top")
            if c.points[:, 2].min() < c.radius - 1e-9:
                raise SpecError(f"cables[{i}].points", "rest shape is below the table top")

    # --- serialisation -------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (arrays become nested lists)."""
        return _to_jsonable(dataclasses.asdict(self))

    def to_json(self, indent: int | None = 1) -> str:
        """JSON text of :meth:`to_dict`."""
        return json.dumps(self.to_dict(), indent=indent, sort_keys=True)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SceneSpec:
        """Inverse of :meth:`to_dict`."""
        cables = tuple(
            CableSpec(**{**c, "rgba": tuple(c["rgba"]), "points": np.asarray(c["points"], float)})
            for c in d["cables"]
        )
        cam = d["camera"]
        camera = CameraSpec(**{**cam, "pos": np.asarray(cam["pos"]), "R": np.asarray(cam["R"])})
        table = TableSpec(
            **{k: tuple(v) if isinstance(v, list) else v for k, v in d["table"].items()}
        )
        lights = tuple(
            LightSpec(tuple(x["pos"]), tuple(x["dir"]), x["diffuse"], x["castshadow"])
            for x in d["lights"]
        )
        sim = SimCfg(
            **{
                **d["sim"],
                "rolling_friction": tuple(d["sim"]["rolling_friction"]),
                "contact_solref": tuple(d["sim"]["contact_solref"]),
                "edge_solref": tuple(d["sim"].get("edge_solref", (0.002, 1.0))),
                # a file from before the field existed ran with MuJoCo's default
                "edge_solimp": (
                    tuple(d["sim"]["edge_solimp"]) if d["sim"].get("edge_solimp") else None
                ),
            }
        )
        extra = {}
        if d.get("distractors"):
            extra["distractors"] = tuple(
                DistractorSpec(
                    **{
                        **x,
                        "xy": tuple(x["xy"]),
                        "size": tuple(x["size"]),
                        "rgba": tuple(x["rgba"]),
                    }
                )
                for x in d["distractors"]
            )
        return cls(
            **extra,
            seed=int(d["seed"]),
            cables=cables,
            table=table,
            camera=camera,
            lights=lights,
            sim=sim,
            pile_centre=tuple(d["pile_centre"]),
            pile_radius=float(d["pile_radius"]),
            target_region=tuple(d["target_region"]),
        )

    @classmethod
    def from_json(cls, text: str) -> SceneSpec:
        """Inverse of :meth:`to_json`."""
        return cls.from_dict(json.loads(text))


def _to_jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _to_jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_to_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _to_jsonable(x.tolist())
    if isinstance(x, (np.floating, float)):
        return round(float(x), 7)
    if isinstance(x, (np.integer,)):
        return int(x)
    return x


def scene_preset(name: str, width: int = 640, height: int = 480) -> SceneCfg:
    """The named scene distribution (:data:`SCENE_PRESETS`) at an image size.

    Raises:
        SpecError: an unknown name.
    """
    if name not in SCENE_PRESETS:
        raise SpecError("--scenes", f"unknown preset {name!r}; one of {sorted(SCENE_PRESETS)}")
    return dataclasses.replace(SCENE_PRESETS[name], width=width, height=height)


def _share_colour(cables: list[CableSpec], rng: np.random.Generator) -> list[CableSpec]:
    """Give two cables (or, one time in three, all) the colour of one of them, each shade
    jittered by a few percent."""
    idx = rng.permutation(len(cables))
    group = idx if rng.uniform() < 1 / 3 else idx[:2]
    base = np.array(cables[int(group[0])].rgba[:3])
    out = list(cables)
    for k in group:
        rgb = np.clip(base * rng.uniform(0.93, 1.07) + rng.normal(0, 0.01, 3), 0, 1)
        out[int(k)] = dataclasses.replace(out[int(k)], rgba=(*map(float, rgb), 1.0))
    return out


def sample_scene(seed: int, cfg: SceneCfg | None = None) -> SceneSpec:
    """Draw a random stacked-cable scene.

    Cables are drawn one after another, each centred at a random point of the pile disc with a
    random orientation and curl, and placed one clearance above the one below, so that after
    settling they lie stacked with crossings.

    Args:
        seed: Non-negative integer; the same seed always gives the same scene.
        cfg: Randomisation ranges (defaults: :class:`SceneCfg`).

    Returns:
        The scene spec (not yet settled: see :meth:`cablesort.sim.World.settle`).
    """
    if int(seed) < 0:
        raise SpecError("seed", f"must be >= 0, got {seed!r}")
    cfg = cfg or SceneCfg()
    lo, hi = cfg.n_cables
    if lo < 1 or hi < lo:
        raise SpecError("n_cables", f"need 1 <= min <= max, got {cfg.n_cables!r}")
    rng = np.random.default_rng(int(seed))
    # the optional scene kinds draw from their own stream, so that a scene without them is
    # drawn exactly as it always was
    extra = np.random.default_rng([int(seed), 0x51])
    n = int(rng.integers(lo, hi + 1))
    cables: list[CableSpec] = []
    z_top = 0.0  # top of the stack so far
    r_prev = 0.0
    for _ in range(n):
        rad = np.sqrt(rng.uniform()) * cfg.pile_radius
        ang = rng.uniform(0, 2 * np.pi)
        centre = np.array([rad * np.cos(ang), rad * np.sin(ang)])
        probe = sample_cable(cfg.cable, rng, centre, 0.0, extra)
        z = (z_top + r_prev + probe.radius + cfg.drop_gap) if cables else probe.radius + 0.001
        # keep the rest shape on the table: shift it back inside if needed
        pts = probe.points.copy()
        pts[:, 2] += z
        half = np.asarray(cfg.table_size) - 0.03
        over = np.maximum(np.abs(pts[:, :2]).max(axis=0) - half, 0)
        pts[:, :2] -= np.sign(pts[:, :2].mean(axis=0)) * over
        cables.append(dataclasses.replace(probe, points=pts))
        z_top, r_prev = float(pts[:, 2].max()), probe.radius
    if len(cables) > 1 and cfg.same_colour_prob > 0 and extra.uniform() < cfg.same_colour_prob:
        cables = _share_colour(cables, extra)

    tilt = np.deg2rad(rng.uniform(0, cfg.cam_tilt))
    tilt_dir = rng.uniform(0, 2 * np.pi)
    h = rng.uniform(*cfg.cam_height)
    target = np.r_[rng.uniform(-0.02, 0.02, 2), 0.0]
    yaw = np.deg2rad(rng.uniform(-cfg.cam_yaw, cfg.cam_yaw))
    fovy = float(rng.uniform(*cfg.fovy))
    sensor = [float(rng.uniform(*r)) for r in (cfg.exposure, cfg.gamma, cfg.noise_std)]
    things: tuple[DistractorSpec, ...] = ()
    if cfg.distractors[1] > 0:
        k = int(extra.integers(cfg.distractors[0], cfg.distractors[1] + 1))
        xy = np.concatenate([c.points[:, :2] for c in cables])
        things = sample_distractors(extra, k, xy)
    table = sample_table(rng, cfg.table_size)
    lights = sample_lights(rng)
    # the later kinds (camera, image size, busy top) draw last from their stream
    width, height = cfg.width, cfg.height
    if cfg.wide_camera_prob > 0 and extra.uniform() < cfg.wide_camera_prob:
        h = extra.uniform(*cfg.wide_cam_height)
        tilt = np.deg2rad(extra.uniform(0, cfg.wide_cam_tilt))
    if cfg.sizes:
        width, height = cfg.sizes[int(extra.integers(len(cfg.sizes)))]
    if cfg.busy_table_prob > 0 and extra.uniform() < cfg.busy_table_prob:
        table = sample_busy_table(extra, cfg.table_size)
    eye = target + h * np.array(
        [np.sin(tilt) * np.cos(tilt_dir), np.sin(tilt) * np.sin(tilt_dir), np.cos(tilt)]
    )
    camera = CameraSpec(
        width=int(width),
        height=int(height),
        fovy=fovy,
        pos=eye,
        R=look_at(eye, target, yaw),
        exposure=sensor[0],
        gamma=sensor[1],
        noise_std=sensor[2],
    )
    spec = SceneSpec(
        seed=int(seed),
        cables=tuple(cables),
        table=table,
        camera=camera,
        lights=lights,
        pile_radius=cfg.pile_radius,
        distractors=things,
    )
    spec.validate()
    return spec


def build_mjspec(scene: SceneSpec, robot: Any | None = None) -> mujoco.MjSpec:
    """Build the MuJoCo model of a scene.

    The cables are ``<flexcomp type="direct">`` elements (MjSpec's ``make_flex`` cannot take
    direct points), parsed into an ``MjSpec``; everything else (table, texture, camera, lights,
    render buffer) is added through the ``MjSpec`` API.

    Args:
        scene: A validated scene.
        robot: A :class:`cablesort.sim.robot.RobotCfg` to add the two arms, or None.

    Returns:
        The spec; ``spec.compile()`` gives the model. Flex ``i`` is cable ``i``.
    """
    scene.validate()
    sim = scene.sim
    cables = "".join(
        cable_mjcf(
            c,
            f"{CABLE_PREFIX}{i}",
            sim.rolling_friction,
            sim.rod_damping,
            sim.contact_solref,
            sim.edge_solref,
            sim.edge_solimp,
        )
        for i, c in enumerate(scene.cables)
    )
    xml = (
        '<mujoco model="cablesort_scene">'
        f'<option timestep="{sim.timestep}" integrator="discrete" solver="{sim.solver}" '
        f'cone="elliptic" impratio="{sim.impratio}" tolerance="{sim.tolerance}"/>'
        f"<worldbody>{cables}</worldbody></mujoco>"
    )
    spec = mujoco.MjSpec.from_string(xml)
    cam = scene.camera
    spec.visual.global_.offwidth = max(int(cam.width), 640)
    spec.visual.global_.offheight = max(int(cam.height), 480)
    spec.visual.quality.shadowsize = 1024
    spec.visual.headlight.ambient = [0.2, 0.2, 0.2]
    spec.visual.headlight.diffuse = [0.15, 0.15, 0.15]
    spec.visual.headlight.specular = [0.0, 0.0, 0.0]

    tex_img = table_texture(scene.table)
    tex = spec.add_texture(
        name="table_tex",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        width=tex_img.shape[1],
        height=tex_img.shape[0],
        nchannel=3,
    )
    tex.data = tex_img.tobytes()
    mat = spec.add_material(name="table_mat")
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "table_tex"
    mat.texrepeat = [scene.table.texrepeat, scene.table.texrepeat]
    mat.reflectance = scene.table.reflectance
    mat.specular = 0.1
    mat.shininess = 0.1
    hx, hy = scene.table.size
    rf, rr = sim.rolling_friction
    spec.worldbody.add_geom(
        name="table",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[hx, hy, 0.02],
        pos=[0.0, 0.0, -0.02],
        material="table_mat",
        condim=6,
        priority=CONTACT_PRIORITY,
        friction=[scene.table.friction, rf, rr],
        solref=list(sim.contact_solref),
    )
    add_distractors(spec, scene.distractors)
    # a floor far below, so the image border never shows the void
    spec.worldbody.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[3, 3, 0.1],
        pos=[0, 0, -0.75],
        rgba=[0.3, 0.3, 0.32, 1],
        contype=0,
        conaffinity=0,
    )
    mj_cam = spec.worldbody.add_camera(name="rgb", pos=list(map(float, cam.pos)))
    mj_cam.quat = list(map(float, cam.mujoco_quat))
    mj_cam.fovy = float(cam.fovy)
    for i, light in enumerate(scene.lights):
        lt = spec.worldbody.add_light(name=f"light{i}", pos=list(light.pos), dir=list(light.dir))
        lt.diffuse = [light.diffuse] * 3
        lt.specular = [0.1, 0.1, 0.1]
        lt.castshadow = bool(light.castshadow)
        lt.cutoff = 60.0
    if robot is not None:
        from cablesort.sim.robot import add_robot

        add_robot(spec, robot)
    return spec
