"""``cablesort bench sim-speed``: physics cost per step and real-time factor by cable count."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cablesort.bench import BENCH_SEED_START
from cablesort.bench.environment import cpu_model, environment, hardware
from cablesort.sim.scene import SceneCfg, sample_scene
from cablesort.sim.world import World

__all__ = ["SimSpeed", "sim_speed", "format_sim_speed", "write_sim_speed"]


@dataclass(frozen=True)
class SimSpeed:
    """Timing of one cable count.

    Attributes:
        n_cables: Cables in the scene.
        n_vertices: Mean rod vertices over the scenes timed.
        ms_per_step: Mean wall time of one physics step, ms (one core).
        rtf: Real-time factor = timestep / wall time per step.
        n_scenes: Scenes timed.
    """

    n_cables: int
    n_vertices: float
    ms_per_step: float
    rtf: float
    n_scenes: int


def sim_speed(
    counts: tuple[int, ...] = (2, 3, 4, 5),
    scenes: int = 3,
    steps: int = 500,
    seed_start: int = BENCH_SEED_START,
    robot: bool = False,
) -> list[SimSpeed]:
    """Time ``steps`` physics steps (drop + settle of the pile) for each cable count.

    Args:
        counts: Cable counts to time.
        scenes: Scenes per count (seeds ``seed_start + k``).
        steps: Steps timed per scene.
        seed_start: First seed.
        robot: Add the two arms (holding their home pose) to every scene.
    """
    from cablesort.sim.robot import RobotCfg

    out = []
    for n in counts:
        cfg = SceneCfg(n_cables=(n, n))
        times, verts = [], []
        dt = 0.0
        for k in range(scenes):
            world = World(sample_scene(seed_start + k, cfg), robot=RobotCfg() if robot else None)
            dt = world.model.opt.timestep
            verts.append(world.model.nflexvert)
            t0 = time.perf_counter()
            world.step(steps)
            times.append((time.perf_counter() - t0) / steps)
        ms = 1000 * float(np.mean(times))
        out.append(SimSpeed(n, float(np.mean(verts)), ms, dt * 1000 / ms, scenes))
    return out


def format_sim_speed(rows: list[SimSpeed], robot: bool = False) -> str:
    """Plain-text table of :func:`sim_speed` results."""
    what = "pile drop + settle" + (", both arms holding home" if robot else "")
    lines = [
        f"sim-speed on {cpu_model()}, one core, timestep 2 ms ({what})",
        f"{'cables':>6} {'vertices':>8} {'ms/step':>8} {'real-time x':>11}",
    ]
    for r in rows:
        lines.append(f"{r.n_cables:>6} {r.n_vertices:>8.0f} {r.ms_per_step:>8.3f} {r.rtf:>11.2f}")
    return "\n".join(lines)


def write_sim_speed(rows: list[SimSpeed], out: str, robot: bool = False) -> Path:
    """``OUT/sim_speed.json`` (``sim_speed.robot.json`` with the arms): the rows, the hardware
    and whether the arms were in; what ``cablesort report`` shows."""
    import dataclasses

    from cablesort.io import atomic_write_json, ensure_writable_dir

    path = ensure_writable_dir(out) / ("sim_speed.robot.json" if robot else "sim_speed.json")
    atomic_write_json(
        path,
        {
            "hardware": hardware(),
            "environment": environment(),
            "robot": robot,
            "rows": [dataclasses.asdict(r) for r in rows],
        },
        indent=1,
    )
    return path
