"""``cablesort bench table1``: gripper pads compared on grasp → lift 10 cm → lateral move 10 cm.

Per scene seed (from 10000 up) the pile is settled once without the robot, rendered, and planned
(ground-truth masks through the structure-aware planner: the oracle configuration; or, with
``masks=MODEL``, a segmenter's masks of the rendered image: pixels to physics); the settled
pile state and the grasp points are then given to a robot world for each pad, so both pads see
the same scene and the same grasp points. Flags come from the physics
(:mod:`cablesort.control.flags`). One JSON line per trial is appended as it ends; a rerun skips
trials already in the file.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import platform
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from cablesort.bench import BENCH_SEED_START
from cablesort.bench.stats import wilson
from cablesort.errors import SpecError
from cablesort.io import atomic_write_json, ensure_writable_dir

__all__ = [
    "PAPER_TABLE1",
    "true_cable",
    "prepare_scene",
    "robot_world",
    "run_trial",
    "summarize_table1",
    "bench_table1",
    "format_table1",
]

PAPER_TABLE1 = {
    "flat": {"grasp": 0.48, "lift": 0.44, "move": 0.38, "slip_disturb": 0.34},
    "eagle_claw": {"grasp": 0.82, "lift": 0.74, "move": 0.68, "slip_disturb": 0.26},
}
FLAGS = ("grasp", "lift", "move", "slip_disturb")
LIFT = 0.10  # m, commanded lift
MOVE = 0.10  # m, commanded lateral move (+y)
SLIP_MAX = 0.010  # m a held point may slide along the cable
DISTURB_MAX = 0.020  # m another cable may move


def settle_and_capture(scene: Any) -> tuple[np.ndarray, np.ndarray, tuple]:
    """Settle a scene without the robot; its camera image, true segmentation and pile state.

    Returns:
        (H, W, 3) uint8 RGB, (H, W) int32 cable index (-1 background), and (qpos, qvel, plastic)
        to copy into a robot world.
    """
    from cablesort.sim.world import World

    with World(scene) as w:
        w.settle()
        rgb = w.render_rgb()
        seg = w.render_segmentation()
        d = w.data
        state = (d.qpos.copy(), d.qvel.copy(), d.plastic.copy() if d.plastic.size else None)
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


def prepare_scene(seed: int, segmenter: Any = None) -> dict[str, Any]:
    """Settle, render and plan one scene without the robot.

    Args:
        seed: Scene seed.
        segmenter: A :class:`~cablesort.perception.Segmenter` whose masks of the rendered image
            are planned on; None: the true masks (oracle).

    Returns:
        ``scene`` (SceneSpec), ``state`` (qpos, qvel, plastic of the settled pile), ``plan``
        (GraspPlan), ``target`` (ground-truth cable index the planned instance shows; -1 if
        none), ``rgb``, ``masks`` (the instance masks planned on) and ``structure``.
    """
    from cablesort.grasp import Calibration, plan_grasp
    from cablesort.sim.scene import sample_scene
    from cablesort.structure import analyze

    scene = sample_scene(seed)
    rgb, seg, state = settle_and_capture(scene)
    if segmenter is None:
        labels = [i for i in range(scene.n_cables) if (seg == i).any()]
        masks = [seg == i for i in labels]
    else:
        masks = [i.mask for i in segmenter.predict(rgb)]
    st = analyze(rgb, masks)
    plan = plan_grasp(st, Calibration(scene.camera.K, scene.camera.T_world_cam, 0.0))
    target = -1
    if plan.ok:
        target = (
            labels[plan.target]
            if segmenter is None
            else true_cable(masks[plan.target], seg, scene.n_cables)
        )
    return {
        "scene": scene,
        "state": state,
        "plan": plan,
        "target": target,
        "rgb": rgb,
        "masks": masks,
        "structure": st,
    }


def robot_world(prep: dict[str, Any], robot: Any) -> Any:
    """A :class:`~cablesort.sim.world.World` with the robot, holding the settled pile of
    :func:`prepare_scene` (the cable dofs come first in both models)."""
    from cablesort.sim.world import World

    w = World(prep["scene"], robot=robot)
    qpos, qvel, plastic = prep["state"]
    nq_c = int(w.model.jnt_qposadr[w.model.joint("left_shoulder_pan").id])
    nv_c = int(w.model.jnt_dofadr[w.model.joint("left_shoulder_pan").id])
    w.data.qpos[:nq_c] = qpos[:nq_c]
    w.data.qvel[:nv_c] = qvel[:nv_c]
    if plastic is not None:
        w.data.plastic[:] = plastic
    mujoco.mj_forward(w.model, w.data)
    return w


def run_trial(
    seed: int,
    pad: str,
    prepared: dict[str, Any] | None = None,
    snapshot: Callable[[str, Any], None] | None = None,
) -> dict[str, Any]:
    """One Table I trial; never raises for physics or planning failures (they are recorded).

    Args:
        seed: Scene seed.
        pad: ``flat`` or ``eagle_claw``.
        prepared: Output of :func:`prepare_scene` (computed if None).
        snapshot: Called as ``snapshot(stage, world)`` after ``grasp``, ``lift`` and ``move``
            (e.g. to render the scene camera).
    """
    from cablesort.control.flags import (
        arc_position,
        finger_contacts,
        held_above_table,
        held_points,
        holding,
        other_displacement,
        travelled,
    )
    from cablesort.control.ik import Unreachable
    from cablesort.control.motion import DualArm
    from cablesort.errors import SimulationUnstable
    from cablesort.sim.gripper import GripperCfg
    from cablesort.sim.robot import RobotCfg

    rec: dict[str, Any] = {"seed": seed, "pad": pad, **{f: False for f in FLAGS}}
    prep = prepared or prepare_scene(seed)
    plan, target = prep["plan"], prep["target"]
    if not plan.ok:
        return {**rec, "failure": f"no_plan:{plan.reason}"}
    if target < 0:  # a segmenter's instance that shows no cable (table texture, shadow)
        return {**rec, "failure": "target_not_a_cable"}
    robot = RobotCfg(gripper=GripperCfg(pad=pad))
    try:
        w = robot_world(prep, robot)
        arms = DualArm(w, robot, seed=seed)
        order = np.argsort(plan.xyz[:, 0])  # the left arm takes the point with smaller x
        pts = {"left": plan.xyz[order[0]], "right": plan.xyz[order[1]]}
        tans = {"left": plan.tangent[order[0]], "right": plan.tangent[order[1]]}
        before = [w.cable_vertices(i) for i in range(w.n_cables)]
        radius = prep["scene"].cables[target].radius
        arms.approach(pts, tans, opening=2 * plan.radius + 0.012)
        arms.descend({a: 0.001 for a in pts})
        arms.close()
        shot = snapshot or (lambda stage, world: None)
        shot("grasp", w)
        rec["contacts_after_close"] = finger_contacts(w, target)
        rec["grasp"] = holding(w, target)
        verts = w.cable_vertices(target)
        s0 = {a: arc_position(verts, w.data.site(f"{a}_tcp").xpos) for a in pts}
        held0 = held_points(w, target, s0)  # the cable's points in the jaws
        up, side = np.array([0.0, 0.0, LIFT]), np.array([0.0, MOVE, 0.0])
        arms.lift(LIFT)
        shot("lift", w)
        held1 = held_points(w, target, s0)
        rec["rise_mm"] = {a: round(1000 * float(held1[a][2] - held0[a][2]), 1) for a in pts}
        rec["lift"] = (
            rec["grasp"]
            and holding(w, target)
            and held_above_table(w, target, radius)
            and travelled(held0, held1, up)
        )
        arms.move({a: side for a in pts})
        shot("move", w)
        held2 = held_points(w, target, s0)
        rec["moved_mm"] = {a: round(1000 * float(held2[a][1] - held1[a][1]), 1) for a in pts}
        rec["move"] = (
            rec["lift"]
            and holding(w, target)
            and held_above_table(w, target, radius)
            and travelled(held1, held2, side)
        )
        after = [w.cable_vertices(i) for i in range(w.n_cables)]
        disturb = other_displacement(before, after, target)
        rec["disturb_mm"] = round(1000 * disturb, 2)
        if rec["grasp"]:  # slip and disturbance are counted over trials that held the cable
            verts = w.cable_vertices(target)
            tcp = {a: w.data.site(f"{a}_tcp").xpos for a in pts}
            slip = max(abs(arc_position(verts, tcp[a]) - s0[a]) for a in pts)
            rec["slip_mm"] = round(1000 * slip, 2)
            rec["slip_disturb"] = bool(slip > SLIP_MAX or disturb > DISTURB_MAX)
        else:
            rec["slip_mm"] = None
            rec["slip_disturb"] = None
        rec["sim_time"] = round(w.time, 3)
        rec["failure"] = (
            None
            if rec["move"]
            else ("grasp" if not rec["grasp"] else "lift" if not rec["lift"] else "move")
        )
        w.close()
    except Unreachable as e:
        rec["failure"] = f"unreachable: {e}"
    except SimulationUnstable as e:
        rec["failure"] = f"sim_unstable: {e}"
    return rec


_SEGMENTERS: dict[tuple[str, str | None], Any] = {}  # one per worker process and model


def _segmenter(masks: str, checkpoint: str | None) -> Any:
    if masks == "gt":
        return None
    if (masks, checkpoint) not in _SEGMENTERS:
        from cablesort.perception.segmenter import get_segmenter

        _SEGMENTERS[masks, checkpoint] = get_segmenter(masks, checkpoint)
    return _SEGMENTERS[masks, checkpoint]


def _seed_job(
    seed: int, pads: tuple[str, ...], masks: str = "gt", checkpoint: str | None = None
) -> list[dict[str, Any]]:
    if masks != "gt":
        import torch

        torch.set_num_threads(1)  # one process per core
    prep = prepare_scene(seed, _segmenter(masks, checkpoint))
    out = []
    for pad in pads:
        r = run_trial(seed, pad, prep)
        r["target"] = prep["target"]
        r["masks"] = masks
        out.append(r)
    return out


def bench_table1(
    out: str | Path,
    trials: int = 50,
    seed_start: int = BENCH_SEED_START,
    workers: int = 1,
    pads: tuple[str, ...] = ("flat", "eagle_claw"),
    progress: bool = True,
    masks: str = "gt",
    checkpoint: str | None = None,
) -> dict[str, Any]:
    """Run (or resume) Table I; returns the summary also written to ``table1.summary.json``.

    ``masks``: ``gt`` (oracle masks; ``table1.jsonl``, ``table1.summary.json``) or a registered
    segmenter planned on from pixels (``table1.<masks>.jsonl``, ``table1.<masks>.summary.json``;
    ``checkpoint``: its weights, default the shipped ones).
    """
    if trials < 1:
        raise SpecError("--trials", f"must be >= 1, got {trials}")
    if workers < 1:
        raise SpecError("--workers", f"must be >= 1, got {workers}")
    _segmenter(masks, checkpoint)  # a missing model or checkpoint fails before any physics
    root = ensure_writable_dir(out)
    stem = "table1" if masks == "gt" else f"table1.{masks}"
    path = root / f"{stem}.jsonl"
    done: dict[tuple[int, str], dict[str, Any]] = {}
    if path.exists():
        for line in path.read_text().splitlines():
            try:
                r = json.loads(line)
                done[(r["seed"], r["pad"])] = r
            except (ValueError, KeyError):
                continue  # a line cut off by an interruption
    seeds = list(range(seed_start, seed_start + trials))
    todo = [s for s in seeds if any((s, p) not in done for p in pads)]
    from tqdm import tqdm

    bar = tqdm(total=len(todo), desc="table1", unit="scene", disable=not progress)
    with open(path, "a") as f:

        def write(recs: list[dict[str, Any]]) -> None:
            for r in recs:
                if (r["seed"], r["pad"]) not in done:
                    done[(r["seed"], r["pad"])] = r
                    f.write(json.dumps(r) + "\n")
            f.flush()
            bar.update()

        if workers == 1:
            for s in todo:
                write(_seed_job(s, pads, masks, checkpoint))
        else:
            with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) as pool:
                futs = {pool.submit(_seed_job, s, pads, masks, checkpoint): s for s in todo}
                for fu in as_completed(futs):
                    try:
                        write(fu.result())
                    except Exception as e:  # a crashed worker must not lose the others' results
                        write(
                            [
                                {
                                    "seed": futs[fu],
                                    "pad": p,
                                    "failure": f"error: {e}",
                                    **{k: False for k in FLAGS},
                                }
                                for p in pads
                            ]
                        )
    bar.close()
    summary = summarize_table1([done[(s, p)] for s in seeds for p in pads if (s, p) in done], pads)
    summary["hardware"] = f"{platform.machine()} CPU"
    summary["masks"] = masks
    atomic_write_json(root / f"{stem}.summary.json", summary, indent=1)
    return summary


def summarize_table1(rows: list[dict[str, Any]], pads: tuple[str, ...]) -> dict[str, Any]:
    """Rates per pad with 95 % Wilson intervals. grasp, lift and move are over all trials;
    slip_disturb over the trials that held the cable (``n_held``): a cable never held cannot
    slip. Also the count of each outcome (``ok`` or the failed stage)."""
    summary: dict[str, Any] = {}
    for pad in pads:
        rs = [r for r in rows if r["pad"] == pad]
        held = [r for r in rs if r["grasp"]]
        summary[pad] = {"n": len(rs), "n_held": len(held), "ci95": {}}
        for k in FLAGS:
            pool = held if k == "slip_disturb" else rs
            hits = sum(bool(r[k]) for r in pool)
            summary[pad][k] = round(hits / len(pool), 4) if pool else None
            summary[pad]["ci95"][k] = [round(v, 3) for v in wilson(hits, len(pool))]
        fails: dict[str, int] = {}
        for r in rs:
            key = (r.get("failure") or "ok").split(":")[0]
            fails[key] = fails.get(key, 0) + 1
        summary[pad]["outcomes"] = fails
    return summary


def format_table1(summary: dict[str, Any]) -> str:
    """Paper's Table I beside ours (with 95 % Wilson intervals)."""
    lines = [
        f"Table I  (paper | ours [95% CI]; masks: {summary.get('masks', 'gt')})",
        f"{'pad':<11}" + "".join(f"{k:>26}" for k in FLAGS),
    ]
    for pad in ("flat", "eagle_claw"):
        if pad not in summary:
            continue
        s = summary[pad]
        cells = "".join(
            f"{PAPER_TABLE1[pad][k]:>8.2f} | "
            + (
                f"{s[k]:.2f} [{s['ci95'][k][0]:.2f},{s['ci95'][k][1]:.2f}]"
                if s[k] is not None
                else f"{'-':>16}"
            )
            for k in FLAGS
        )
        lines.append(f"{pad:<11}{cells}   n={s['n']} (slip/disturb over n_held={s['n_held']})")
    for pad in ("flat", "eagle_claw"):
        if pad in summary:
            lines.append(f"  {pad} outcomes: {summary[pad]['outcomes']}")
    return "\n".join(lines)
