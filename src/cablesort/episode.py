"""A sorting episode: observe → segment → plan → grasp → lift → straighten → carry → release →
re-observe, in one persistent world, until the pile is sorted, nothing graspable is left, or the
step budget is spent.

Every observation is a camera image of the world as it is now (the arms at home, out of view);
the controller plans on it through the calibration it believes in; every outcome is read from
the physics. A failed grasp is followed by the next observation: the planner sees the pile as
the failure left it and plans again, keeping its grasp points away from those of every pick
that did not lift its cable (``GraspCfg.avoid_margin``): the same calibration error would
repeat the same failure on the same points. Bounded by ``max_steps`` and
``max_failed_in_row``. Cables already lying in the target region are not picked again: the
controller knows where the region is and drops instances whose centre lies in it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cablesort.straightening import StraightenCfg

__all__ = ["EpisodeCfg", "run_episode", "sorted_cables"]


@dataclass(frozen=True)
class EpisodeCfg:
    """Episode settings.

    Attributes:
        rule: Stop rule of every stretch.
        errors: Error preset (drawn once per scene: one calibration for the whole episode).
        max_steps: Picks tried at most (a failed one counts).
        max_failed_in_row: The episode gives up after this many picks in a row that left the
            cable where it was (not lifted).
        sim_budget: Simulated seconds at most; no new pick starts after it, s.
        straighten: Grasp, stretch and placing settings (``pad`` among them).
        region_fraction: Share of a cable's vertices in the target region for it to count as
            sorted.
        disturb_max: Another cable moved farther than this during a step (m, largest vertex
            displacement) is recorded as dragged along.
    """

    rule: str = "force_jump"
    errors: str = "realistic"
    max_steps: int = 8
    max_failed_in_row: int = 3
    sim_budget: float = 400.0
    straighten: StraightenCfg = field(default_factory=StraightenCfg)
    region_fraction: float = 0.9
    disturb_max: float = 0.02


def sorted_cables(world: Any, region: tuple[float, float, float, float], share: float) -> list[int]:
    """Cables with at least ``share`` of their vertices inside ``region`` (x0, y0, x1, y1), m."""
    out = []
    for i in range(world.n_cables):
        v = world.cable_vertices(i)
        inside = (
            (v[:, 0] >= region[0])
            & (v[:, 0] <= region[2])
            & (v[:, 1] >= region[1])
            & (v[:, 1] <= region[3])
        )
        if inside.mean() >= share:
            out.append(i)
    return out


def _outside_region(masks: list[np.ndarray], calib: Any, region, radius: float = 0.003):
    """The masks whose centre pixel, lifted to the table, lies outside the target region."""
    keep = []
    for m in masks:
        ys, xs = np.nonzero(m)
        if len(xs) == 0:
            continue
        c = calib.lift(np.array([[xs.mean(), ys.mean()]]), radius)[0]
        inside = region[0] <= c[0] <= region[2] and region[1] <= c[1] <= region[3]
        if not (np.isfinite(c).all() and inside):
            keep.append(m)
    return keep


def run_episode(
    seed: int,
    segmenter: Any = None,
    cfg: EpisodeCfg | None = None,
    snapshot: Callable[[str, Any], None] | None = None,
    progress: Callable[[str], None] | None = None,
    on_plan: Callable[[int, np.ndarray, Any, Any], None] | None = None,
    on_tick: Callable[[Any], None] | None = None,
) -> dict[str, Any]:
    """Sort scene ``seed``.

    Args:
        seed: Scene seed.
        segmenter: A :class:`~cablesort.perception.Segmenter`; None: the true masks (oracle).
        cfg: Settings.
        snapshot: Called as ``snapshot(f"{step}:{stage}", world)`` at ``observe``, at every
            stage of a pick (``grasp``, ``lift``, ``<rule>:stretched``, ``<rule>:placed``) and
            once at ``end``, the episode over.
        progress: Called with a one-line summary after each step.
        on_plan: Called as ``on_plan(step, rgb, structure, plan)`` after each plan.
        on_tick: Called with the world after every control tick (a video recorder).

    Returns:
        JSON-ready record: ``seed``, ``n_cables``, ``steps`` (one row per pick: the Table III
        row of that pick without its trace, plus ``step``, ``target`` (the true cable the
        planned instance shows, or the nearest one when ``target_is_cable`` is false),
        ``moved_mm`` (per cable, its largest vertex displacement over the step), ``dragged``
        (other cables moved more than ``disturb_max``), ``fell_back`` (lifted but not in the
        region after the step), ``sorted_after``, ``sim_time_step`` and ``sim_time_total``),
        ``traces`` (per step, its force trace or None), ``sorted`` (the cables in the target
        region at the end), ``n_sorted``, ``cleared`` (all sorted), ``end`` (``sorted``,
        ``no_graspable:<why>``, ``max_steps``, ``gave_up: ...``, ``sim_budget``,
        ``unreachable: ...`` or
        ``sim_unstable: ...``) and ``sim_time`` (s).
    """
    from cablesort.control.flags import (
        cable_sag,
        held_above_table,
        held_points,
        holding,
        travelled,
    )
    from cablesort.control.ik import Unreachable
    from cablesort.control.motion import DualArm
    from cablesort.error_model import draw_errors, error_preset
    from cablesort.errors import SimulationUnstable
    from cablesort.pipeline import (
        PileState,
        PreparedScene,
        grasp_target,
        nearest_cable,
        plan_image,
        settle_and_capture,
        true_cable,
        world_with_pile,
    )
    from cablesort.sim.gripper import GripperCfg
    from cablesort.sim.robot import RobotCfg
    from cablesort.sim.scene import sample_scene
    from cablesort.straightening import slack_mm, straighten_and_place

    cfg = cfg or EpisodeCfg()
    scfg = cfg.straighten
    model = error_preset(cfg.errors)
    shot = snapshot or (lambda stage, world: None)
    say = progress or (lambda line: None)
    scene = sample_scene(seed)
    region = scene.target_region
    _, _, state = settle_and_capture(scene)
    draw = draw_errors(model, seed)
    calib = draw.believed_calibration(scene.camera.K, scene.camera.T_world_cam, 0.0)
    robot = RobotCfg(gripper=GripperCfg(pad=scfg.pad))
    w = world_with_pile(scene, state, robot)
    arms = DualArm(w, robot, ft=model.ft, seed=seed)
    arms.on_tick = on_tick
    rec: dict[str, Any] = {"seed": seed, "n_cables": scene.n_cables, "errors": cfg.errors}
    rec["rule"], rec["pad"] = cfg.rule, scfg.pad
    steps: list[dict[str, Any]] = []
    traces: list[Any] = []
    lane, end, failed_in_row = 0, "max_steps", 0
    failed_at: list[np.ndarray] = []  # x-y of grasp points that did not lift their cable
    try:
        for k in range(cfg.max_steps):
            if w.time >= cfg.sim_budget:
                end = "sim_budget"
                break
            done = sorted_cables(w, region, cfg.region_fraction)
            if len(done) == scene.n_cables:
                end = "sorted"
                break
            rgb, seg = w.render_rgb(), w.render_segmentation()
            shot(f"{k}:observe", w)
            if segmenter is None:
                labels = [i for i in range(scene.n_cables) if (seg == i).any()]
                masks = [seg == i for i in labels]
            else:
                masks = [i.mask for i in segmenter.predict(rgb)]
            masks = _outside_region(masks, calib, region)
            avoid = np.array(failed_at) if failed_at else None
            st, plan = plan_image(rgb, masks, calib, avoid=avoid)
            if on_plan is not None:
                on_plan(k, rgb, st, plan)
            if not plan.ok:
                end = f"no_graspable:{plan.reason}"
                break
            target = true_cable(masks[plan.target], seg, scene.n_cables)
            is_cable = target >= 0
            if not is_cable:  # a false instance: the pick still happens; scored on the
                target = nearest_cable(masks[plan.target], seg)  # cable it could meet
            d = w.data
            pile = PileState(d.qpos.copy(), d.qvel.copy(), d.plastic.copy())
            prep = PreparedScene(
                seed, scene, pile, rgb, seg, masks, st, plan, target, cfg.errors, draw, calib
            )
            base: dict[str, Any] = {"step": k, "target": target, "target_is_cable": is_cable}
            base.update(grasp=False, lifted=False, straightened=False, placed=False, task=False)
            before = [w.cable_vertices(i) for i in range(scene.n_cables)]
            t_step = w.time
            if target < 0:
                row = {**base, "reason": "target_not_a_cable", "failure": "no cable in view"}
            else:
                g = grasp_target(prep, scfg.pad, scfg.descend_depth, base, world=w, arms=arms)
                shot(f"{k}:grasp", w)
                base["slack_mm"] = slack_mm(g)
                radius = scene.cables[target].radius
                up = np.array([0.0, 0.0, scfg.lift])
                arms.lift(scfg.lift)
                shot(f"{k}:lift", w)
                base["lifted"] = bool(
                    base["grasp"]
                    and holding(w, target)
                    and held_above_table(w, target, radius)
                    and travelled(g.held, held_points(w, target, g.arcs), up, scfg.travel_tol)
                )
                if base["lifted"]:
                    base["sag_lift_mm"] = round(1000 * cable_sag(w, target)[0], 2)
                    row = straighten_and_place(
                        w,
                        arms,
                        prep,
                        cfg.rule,
                        scfg,
                        lane,
                        base,
                        lambda s, x, k=k: shot(f"{k}:{s}", x),
                    )
                    if "placed" in row and "in_region" in row:
                        lane = min(lane + 1, scfg.place.n_lanes - 1)  # released in that lane
                else:
                    reason = "missed" if not base["grasp"] else "not_lifted"
                    row = {**base, "reason": reason, "failure": reason}
                    arms.open()
            arms.home()
            traces.append(row.pop("trace", None))
            moved = {
                i: float(np.linalg.norm(w.cable_vertices(i) - v0, axis=1).max())
                for i, v0 in enumerate(before)
            }
            row["moved_mm"] = {str(i): round(1000 * m, 1) for i, m in moved.items()}
            row["dragged"] = [i for i, m in moved.items() if i != target and m > cfg.disturb_max]
            row["sorted_after"] = sorted_cables(w, region, cfg.region_fraction)
            # lifted, then let go or released outside the region: back on the table unsorted
            row["fell_back"] = bool(row.get("lifted") and target not in row["sorted_after"])
            row["sim_time_step"] = round(w.time - t_step, 2)
            row["sim_time_total"] = round(w.time, 2)
            steps.append(row)
            failed_in_row = 0 if row.get("lifted") else failed_in_row + 1
            if not row.get("lifted") and plan.ok:
                failed_at += [p[:2].copy() for p in plan.xyz]
            say(
                f"step {k}: cable {target} -> {row['reason']}; sorted "
                f"{len(row['sorted_after'])}/{scene.n_cables} at {w.time:.0f} s simulated"
            )
            if failed_in_row >= cfg.max_failed_in_row:
                end = f"gave_up: {failed_in_row} picks in a row not lifted"
                break
    except Unreachable as e:
        end = f"unreachable: {e}"
    except SimulationUnstable as e:
        end = f"sim_unstable: {e}"
    final = sorted_cables(w, region, cfg.region_fraction)
    if len(final) == scene.n_cables:
        end = "sorted"
    shot(f"{len(steps)}:end", w)
    rec.update(
        steps=steps,
        traces=traces,
        sorted=final,
        n_sorted=len(final),
        cleared=len(final) == scene.n_cables,
        end=end,
        sim_time=round(w.time, 2),
    )
    w.close()
    return rec
