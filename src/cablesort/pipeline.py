"""The pipeline, one stage after the other: scene → pixels → masks → structure → plan → physics.

One seed through :func:`prepare_scene` then :func:`run_trial`:

1. ``sample_scene(seed)`` draws the scene; :func:`settle_and_capture` settles the pile without
   the robot and renders the calibrated camera (RGB and the true segmentation);
2. the masks: a segmenter's prediction on the RGB image (or the true masks: the oracle);
3. :func:`plan_image`: structure (centerlines, crossings, over/under) and the grasp pair;
4. :func:`run_trial`: the settled pile is copied into a world with both arms
   (:func:`robot_world`), which approach, descend, close, lift and move; every flag is read
   from the physics (:mod:`cablesort.control.flags`).

The demo, the benches and ``cablesort plan`` call these; a bench keeps only what is its own
(seed lists, result files, summaries).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cablesort.control.flags import TRAVEL_TOL
from cablesort.error_model import ErrorDraw, draw_errors, error_preset
from cablesort.geometry import polyline_distance
from cablesort.grasp import Calibration, GraspCfg, GraspPlan

__all__ = [
    "TrialCfg",
    "PileState",
    "PreparedScene",
    "plan_image",
    "settle_and_capture",
    "true_cable",
    "prepare_scene",
    "capture_scene",
    "nearest_cable",
    "robot_world",
    "world_with_pile",
    "run_trial",
    "STAGES",
    "REASONS",
    "failure_reason",
    "Grasped",
    "plan_refusal",
    "grasp_target",
]

STAGES = ("grasp", "lift", "move", "slip_disturb")
"""The flags of a trial, in order (``slip_disturb`` is None when nothing was held)."""


@dataclass(frozen=True)
class TrialCfg:
    """One grasp → lift → move trial.

    Attributes:
        pad: Fingertip pad, ``flat`` or ``eagle_claw``.
        lift: Commanded lift, m.
        move: Commanded lateral move (world +y), m.
        slip_max: A held point may slide this far along the cable (m) before it counts as slip.
        disturb_max: Another cable may move this far (m) before it counts as disturbed.
        travel_tol: How far (m) the held cable points may fall short of the lift or move.
        grasp: Planner settings.
        descend_depth: How far below the believed table (m) the guarded descent may go; it
            normally stops earlier, on the wrist-force rise at contact.
    """

    pad: str = "eagle_claw"
    lift: float = 0.10
    move: float = 0.10
    slip_max: float = 0.010
    disturb_max: float = 0.020
    travel_tol: float = TRAVEL_TOL
    grasp: GraspCfg = field(default_factory=GraspCfg)
    descend_depth: float = 0.01


@dataclass(frozen=True)
class PileState:
    """A settled pile: the cable part of ``qpos`` / ``qvel`` (and the plastic state)."""

    qpos: np.ndarray
    qvel: np.ndarray
    plastic: np.ndarray | None


@dataclass(frozen=True)
class PreparedScene:
    """A settled, rendered and planned scene, before any robot moves.

    Attributes:
        seed: Scene seed.
        scene: The :class:`~cablesort.sim.scene.SceneSpec`.
        state: The settled pile.
        rgb: (H, W, 3) uint8 camera image.
        seg: (H, W) int32 true cable index per pixel (-1 background); for flags and metrics only.
        masks: The (H, W) bool instance masks planned on.
        structure: :class:`~cablesort.structure.Structure` of those masks.
        plan: The grasp plan.
        target: The true cable the planned instance shows (-1: none, or no plan).
        errors: Name of the error preset the plan was made under.
        error_draw: This scene's errors (:class:`~cablesort.error_model.ErrorDraw`).
        calib: The calibration the controller believes in (what the plan was lifted with).
    """

    seed: int
    scene: Any
    state: PileState
    rgb: np.ndarray
    seg: np.ndarray
    masks: list[np.ndarray]
    structure: Any
    plan: GraspPlan
    target: int
    errors: str
    error_draw: ErrorDraw
    calib: Calibration


def plan_image(
    rgb: np.ndarray,
    masks: list[np.ndarray],
    calib: Calibration | None,
    cfg: GraspCfg | None = None,
    avoid: np.ndarray | None = None,
) -> tuple[Any, GraspPlan | None]:
    """Structure of the instance masks of one image, and the grasp pair on it.

    Args:
        rgb: (H, W, 3) uint8 image (its colours decide over/under).
        masks: (H, W) bool instance masks.
        calib: The camera over the table; None: structure only (the plan is None).
        cfg: Planner settings.
        avoid: (K, 2) world x-y points the grasp points must keep away from
            (:func:`~cablesort.grasp.plan_grasp`).

    Returns:
        (:class:`~cablesort.structure.Structure`, :class:`~cablesort.grasp.GraspPlan` or None).
    """
    from cablesort.grasp import plan_grasp
    from cablesort.structure import analyze

    st = analyze(rgb, masks)
    return st, (None if calib is None else plan_grasp(st, calib, cfg or GraspCfg(), avoid))


def settle_and_capture(scene: Any) -> tuple[np.ndarray, np.ndarray, PileState]:
    """Settle a scene without the robot; its camera image, true segmentation and pile state.

    Returns:
        (H, W, 3) uint8 RGB, (H, W) int32 cable index (-1 background), and the pile state to
        copy into a robot world.
    """
    from cablesort.sim.world import World

    with World(scene) as w:
        w.settle()
        rgb = w.render_rgb()
        seg = w.render_segmentation()
        d = w.data
        state = PileState(
            d.qpos.copy(), d.qvel.copy(), d.plastic.copy() if d.plastic.size else None
        )
    return rgb, seg, state


def true_cable(mask: np.ndarray, seg: np.ndarray, n_cables: int) -> int:
    """The true cable most of a (predicted) mask's pixels show; -1 if it covers none.

    Args:
        mask: (H, W) bool instance mask.
        seg: (H, W) int32 true cable index per pixel (-1 background).
        n_cables: Cables in the scene.
    """
    votes = np.bincount(seg[mask & (seg >= 0)], minlength=n_cables)
    return int(votes.argmax()) if votes.sum() else -1


def prepare_scene(
    seed: int,
    segmenter: Any = None,
    grasp: GraspCfg | None = None,
    errors: str = "realistic",
    captured: tuple[Any, np.ndarray, np.ndarray, PileState] | None = None,
) -> PreparedScene:
    """Settle, render, segment and plan one scene without the robot.

    Args:
        seed: Scene seed.
        segmenter: A :class:`~cablesort.perception.Segmenter` whose masks of the rendered image
            are planned on; None: the true masks (oracle).
        grasp: Planner settings.
        errors: Error preset (:data:`~cablesort.error_model.ERROR_PRESETS`): the plan is lifted
            through the believed calibration, drawn from the seed.
        captured: ``(scene, rgb, seg, state)`` of this seed, already settled and rendered
            (:func:`capture_scene`): several segmenters planned on one settle.

    Raises:
        SpecError: an unknown error preset.
    """
    model = error_preset(errors)
    scene, rgb, seg, state = captured if captured is not None else capture_scene(seed)
    if segmenter is None:
        labels = [i for i in range(scene.n_cables) if (seg == i).any()]
        masks = [seg == i for i in labels]
    else:
        masks = [i.mask for i in segmenter.predict(rgb)]
    draw = draw_errors(model, seed)
    calib = draw.believed_calibration(scene.camera.K, scene.camera.T_world_cam, 0.0)
    st, plan = plan_image(rgb, masks, calib, grasp)
    target = -1
    if plan.ok:
        target = (
            labels[plan.target]
            if segmenter is None
            else true_cable(masks[plan.target], seg, scene.n_cables)
        )
    return PreparedScene(seed, scene, state, rgb, seg, masks, st, plan, target, errors, draw, calib)


def capture_scene(seed: int) -> tuple[Any, np.ndarray, np.ndarray, PileState]:
    """``(scene, rgb, seg, state)``: scene ``seed`` drawn, settled and rendered
    (:func:`settle_and_capture`)."""
    from cablesort.sim.scene import sample_scene

    scene = sample_scene(seed)
    return (scene, *settle_and_capture(scene))


def nearest_cable(mask: np.ndarray, seg: np.ndarray) -> int:
    """The true cable whose pixels lie nearest a mask (-1: an empty mask or no cable in view).

    Scoring only: a pick planned on an instance that shows no cable (table texture, a shadow)
    is still carried out, and its flags are read on the cable it could meet.
    """
    import cv2

    ys, xs = np.nonzero(mask)
    if len(xs) == 0:
        return -1
    fg = seg >= 0
    if not fg.any():
        return -1
    dist, idx = cv2.distanceTransformWithLabels(
        (~fg).astype(np.uint8), cv2.DIST_L2, 5, labelType=cv2.DIST_LABEL_PIXEL
    )
    k = int(np.argmin(dist[ys, xs]))
    lab = idx[ys[k], xs[k]]
    py, px = np.nonzero((idx == lab) & fg)
    return int(seg[py[0], px[0]]) if len(px) else -1


def robot_world(prep: PreparedScene, robot: Any) -> Any:
    """A :class:`~cablesort.sim.world.World` with the robot, holding the settled pile of
    ``prep`` (:func:`world_with_pile`)."""
    return world_with_pile(prep.scene, prep.state, robot)


def world_with_pile(scene: Any, state: PileState, robot: Any) -> Any:
    """A :class:`~cablesort.sim.world.World` of ``scene`` with the robot at home, holding the
    settled pile ``state`` (the cable dofs come first in both models)."""
    import mujoco

    from cablesort.sim.world import World

    w = World(scene, robot=robot)
    arm0 = w.model.joint("left_shoulder_pan_joint").id
    nq_c, nv_c = int(w.model.jnt_qposadr[arm0]), int(w.model.jnt_dofadr[arm0])
    w.data.qpos[:nq_c] = state.qpos[:nq_c]
    w.data.qvel[:nv_c] = state.qvel[:nv_c]
    if state.plastic is not None:
        w.data.plastic[:] = state.plastic
    mujoco.mj_forward(w.model, w.data)
    return w


@dataclass
class Grasped:
    """A world right after both grippers closed on the planned points.

    Attributes:
        world: The world with the robot.
        arms: Its :class:`~cablesort.control.motion.DualArm`.
        points: Per arm, where it was sent (the planned point plus its TCP error), m.
        before: Every cable's (n_i, 3) vertices before the robot moved, m.
        arcs: Per arm, the arc length (m) of the target cable's point in its jaws at closing.
        held: Per arm, that point's (3,) position at closing, m.
    """

    world: Any
    arms: Any
    points: dict[str, np.ndarray]
    before: list[np.ndarray]
    arcs: dict[str, float]
    held: dict[str, np.ndarray]


def plan_refusal(prep: PreparedScene) -> dict[str, str] | None:
    """``failure`` and ``reason`` of a scene the robot never tries (no plan, or a planned
    instance that shows no cable); None when it has a target."""
    if not prep.plan.ok:
        return {"failure": f"no_plan:{prep.plan.reason}", "reason": "no_plan"}
    if prep.target < 0:  # a segmenter's instance that shows no cable (table texture, shadow)
        return {"failure": "target_not_a_cable", "reason": "target_not_a_cable"}
    return None


def grasp_target(
    prep: PreparedScene,
    pad: str,
    descend_depth: float,
    rec: dict[str, Any],
    world: Any = None,
    arms: Any = None,
) -> Grasped:
    """Approach, guarded descent and closing on the planned pair, in a fresh robot world (or in
    ``world`` with its ``arms``, both given: an episode's next pick).

    Records into ``rec``: ``touched``, ``plan_axis_mm``, ``exec_offset_mm``,
    ``axis_offset_mm``, ``contacts_after_close``, ``grasp`` and ``pinch_mm``
    (:func:`run_trial` says what each is).

    Raises:
        Unreachable, SimulationUnstable: from the physics (a world made here is closed first).
    """
    from cablesort.control.motion import DualArm
    from cablesort.sim.gripper import GripperCfg
    from cablesort.sim.robot import RobotCfg

    if world is not None:
        return _grasp(prep, descend_depth, rec, world, arms)
    robot = RobotCfg(gripper=GripperCfg(pad=pad))
    w = robot_world(prep, robot)
    try:
        arms = DualArm(w, robot, ft=error_preset(prep.errors).ft, seed=prep.seed)
        return _grasp(prep, descend_depth, rec, w, arms)
    except BaseException:
        w.close()  # our own world: nobody else can close it
        raise


def _grasp(
    prep: PreparedScene, descend_depth: float, rec: dict[str, Any], w: Any, arms: Any
) -> Grasped:
    """:func:`grasp_target` in a given world."""
    from cablesort.control.flags import (
        arc_position,
        finger_contacts,
        held_points,
        holding,
        pinch_height,
    )

    plan, target = prep.plan, prep.target
    order = np.argsort(plan.xyz[:, 0])  # the left arm takes the point with smaller x
    # where each gripper really goes when told the planned point: plus its TCP offset
    planned = {"left": plan.xyz[order[0]], "right": plan.xyz[order[1]]}
    tcp_err = prep.error_draw.tcp
    pts = {a: p + tcp_err[a] for a, p in planned.items()}
    tans = {"left": plan.tangent[order[0]], "right": plan.tangent[order[1]]}
    before = [w.cable_vertices(i) for i in range(w.n_cables)]
    arms.approach(pts, tans, opening=2 * plan.radius + 0.012)
    floor = prep.calib.table_z - descend_depth  # below the believed table
    rec["touched"] = arms.descend({a: floor + tcp_err[a][2] for a in pts})
    tcp = {a: w.data.site(f"{a}_tcp").xpos[:2] for a in pts}
    axis0, axis = before[target][:, :2], w.cable_vertices(target)[:, :2]
    mm = lambda d: round(1000 * float(d), 2)  # noqa: E731
    # horizontal distances, mm: the planned point from the true cable axis of the settled
    # pile (perception and calibration), the gripper at closing from the planned point (TCP
    # offset, tracking) and from the cable's axis then (both, and the cable pushed aside)
    rec["plan_axis_mm"] = {a: mm(polyline_distance(axis0, planned[a][:2])) for a in pts}
    rec["exec_offset_mm"] = {a: mm(np.linalg.norm(tcp[a] - planned[a][:2])) for a in pts}
    rec["axis_offset_mm"] = {a: mm(polyline_distance(axis, tcp[a])) for a in pts}
    arms.close()
    rec["contacts_after_close"] = finger_contacts(w, target)
    rec["grasp"] = holding(w, target)
    verts = w.cable_vertices(target)
    s0 = {a: arc_position(verts, w.data.site(f"{a}_tcp").xpos) for a in pts}
    held0 = held_points(w, target, s0)  # the cable's points in the jaws
    # where the pads press on the cable: mean contact height above its axis there, mm
    rec["pinch_mm"] = {
        a: (None if (z := pinch_height(w, target, a)) is None else mm(z - held0[a][2])) for a in pts
    }
    return Grasped(w, arms, pts, before, s0, held0)


def run_trial(
    prep: PreparedScene,
    cfg: TrialCfg | None = None,
    snapshot: Callable[[str, Any], None] | None = None,
) -> dict[str, Any]:
    """Grasp the planned points with both arms, lift, move; never raises for physics or
    planning failures (they are recorded).

    Flags (all read from the simulation): ``grasp``: both pads of both grippers touch the target
    after closing; ``lift`` / ``move``: still so after the lift / move, the cable clear of the
    table near each gripper, and the cable's held points risen / moved the commanded distance
    (within ``cfg.travel_tol``); ``slip_disturb`` (only when held, else None): a held point slid
    more than ``slip_max`` along the cable, or another cable moved more than ``disturb_max``.

    Args:
        prep: A :func:`prepare_scene` result.
        cfg: Trial settings.
        snapshot: Called as ``snapshot(stage, world)`` after ``grasp``, ``lift`` and ``move``.

    Returns:
        One JSON-ready record: ``seed``, ``pad``, the flags, ``failure`` (None, the first failed
        stage, ``no_plan:<why>``, ``target_not_a_cable``, ``unreachable: …`` or
        ``sim_unstable: …``) and the measurements behind the flags.
    """
    from cablesort.control.flags import (
        arc_position,
        held_above_table,
        held_points,
        holding,
        other_displacement,
        travelled,
    )
    from cablesort.control.ik import Unreachable
    from cablesort.errors import SimulationUnstable

    cfg = cfg or TrialCfg()
    rec: dict[str, Any] = {"seed": prep.seed, "pad": cfg.pad, **{f: False for f in STAGES}}
    rec["errors"], rec["error_draw"] = prep.errors, prep.error_draw.to_dict()
    if (refusal := plan_refusal(prep)) is not None:
        return {**rec, **refusal}
    target = prep.target
    radius = prep.scene.cables[target].radius
    shot = snapshot or (lambda stage, world: None)
    g = None
    try:
        g = grasp_target(prep, cfg.pad, cfg.descend_depth, rec)
        w, arms, pts, before, s0, held0 = g.world, g.arms, g.points, g.before, g.arcs, g.held
        shot("grasp", w)

        def stage(name: str, key: str, delta: np.ndarray, start: dict, prev: bool):
            """Both TCPs by ``delta``; the stage's flag and where the held points are now."""
            arms.move({a: delta for a in pts})
            shot(name, w)
            now = held_points(w, target, s0)
            k = int(np.argmax(np.abs(delta)))  # the commanded axis
            rec[key] = {a: round(1000 * float(now[a][k] - start[a][k]), 1) for a in pts}
            ok = (
                prev
                and holding(w, target)
                and held_above_table(w, target, radius)
                and travelled(start, now, delta, cfg.travel_tol)
            )
            return ok, now

        up, side = np.array([0.0, 0.0, cfg.lift]), np.array([0.0, cfg.move, 0.0])
        rec["lift"], held1 = stage("lift", "rise_mm", up, held0, rec["grasp"])
        rec["move"], _ = stage("move", "moved_mm", side, held1, rec["lift"])
        after = [w.cable_vertices(i) for i in range(w.n_cables)]
        disturb = other_displacement(before, after, target)
        rec["disturb_mm"] = round(1000 * disturb, 2)
        if rec["grasp"]:  # slip and disturbance are counted over trials that held the cable
            verts = w.cable_vertices(target)
            tcp = {a: w.data.site(f"{a}_tcp").xpos for a in pts}
            slip = max(abs(arc_position(verts, tcp[a]) - s0[a]) for a in pts)
            rec["slip_mm"] = round(1000 * slip, 2)
            rec["slip_disturb"] = bool(slip > cfg.slip_max or disturb > cfg.disturb_max)
        else:
            rec["slip_mm"] = None
            rec["slip_disturb"] = None
        rec["sim_time"] = round(w.time, 3)
        rec["failure"] = (
            None
            if rec["move"]
            else ("grasp" if not rec["grasp"] else "lift" if not rec["lift"] else "move")
        )
        rec["reason"] = failure_reason(rec, cfg)
    except Unreachable as e:
        rec["failure"] = f"unreachable: {e}"
        rec["reason"] = "unreachable"
    except SimulationUnstable as e:
        rec["failure"] = f"sim_unstable: {e}"
        rec["reason"] = "sim_unstable"
    finally:
        if g is not None:
            g.world.close()
    return rec


PINCH_ABOVE_MM = 1.0
"""A pad squeezing a cable from the side touches it at its axis height (``pinch_mm`` about 0);
contacts more than this (mm) above the axis press on its upper flank."""

REASONS = (
    "ok",
    "missed",
    "pinched_above_equator",
    "slipped_on_lift",
    "slipped_on_move",
    "slipped_in_hand",
    "disturbed_neighbour",
)
"""Why a trial ended as it did, the first that applies (:func:`failure_reason`); a trial that
never reached the robot has ``no_plan``, ``target_not_a_cable``, ``unreachable`` or
``sim_unstable``."""


def failure_reason(rec: dict[str, Any], cfg: TrialCfg) -> str:
    """The reason behind a finished trial's flags (one of :data:`REASONS`):

    ``missed``: some pad did not touch the cable after closing; ``pinched_above_equator``: held,
    but the lift failed and a gripper had pressed on the cable above its axis
    (``pinch_mm`` > :data:`PINCH_ABOVE_MM`: the squeeze pushes it out of the jaws);
    ``slipped_on_lift`` / ``slipped_on_move``: held, then that stage failed;
    ``slipped_in_hand``: moved, but a held point slid more than ``slip_max``;
    ``disturbed_neighbour``: moved, but another cable moved more than ``disturb_max``; ``ok``:
    none of these.
    """
    if not rec["grasp"]:
        return "missed"
    if not rec["lift"]:
        pinch = [v for v in (rec.get("pinch_mm") or {}).values() if v is not None]
        above = pinch and max(pinch) > PINCH_ABOVE_MM
        return "pinched_above_equator" if above else "slipped_on_lift"
    if not rec["move"]:
        return "slipped_on_move"
    if (rec.get("slip_mm") or 0.0) > 1000 * cfg.slip_max:
        return "slipped_in_hand"
    if (rec.get("disturb_mm") or 0.0) > 1000 * cfg.disturb_max:
        return "disturbed_neighbour"
    return "ok"
