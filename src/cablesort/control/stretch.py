"""The stretch primitive: pull a lifted cable apart until a stop rule fires.

Paper eq. 1: the pull direction is the horizontal projection of the line from the left to the
right gripper, ``d = Π_xy(x_R - x_L) / ||Π_xy(x_R - x_L)||``; the left TCP moves along ``-d``
and the right along ``+d`` at the same speed, each at its lifted height and orientation, while
the rule reads both wrists at the control rate (100 Hz). The positions come from the
controller's own state (commanded poses, and its encoders for how far it has pulled); the forces
from the noisy wrist sensors. Nothing here reads the cable.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cablesort.control.motion import DualArm
from cablesort.control.straighten import StopRule
from cablesort.errors import SpecError

__all__ = ["StretchCfg", "StretchResult", "pull_direction", "stretch"]


@dataclass(frozen=True)
class StretchCfg:
    """Stretch settings (the same for every stop rule).

    Attributes:
        speed: TCP speed of each arm, m/s (the grippers separate at twice this).
        max_pull: Largest pull, both arms' travel together, m.
        bias_reads: Force readings per arm averaged into the bias before the pull (one per
            control tick, the arms at rest).
        hold: Time the arms hold still after the stop, s (the straightened check follows it).
    """

    speed: float = 0.01
    max_pull: float = 0.12
    bias_reads: int = 20
    hold: float = 0.5

    def validate(self) -> None:
        """Raise :class:`SpecError` naming the first impossible field."""
        if not 0 < self.speed <= 0.1:
            raise SpecError("stretch.speed", f"must be in (0, 0.1] m/s, got {self.speed!r}")
        if self.max_pull <= 0:
            raise SpecError("stretch.max_pull", f"must be > 0 m, got {self.max_pull!r}")
        if self.bias_reads < 1:
            raise SpecError("stretch.bias_reads", f"must be >= 1, got {self.bias_reads!r}")
        if self.hold < 0:
            raise SpecError("stretch.hold", f"must be >= 0 s, got {self.hold!r}")


@dataclass
class StretchResult:
    """What one stretch did.

    Attributes:
        reason: ``event`` (the rule's own condition) or ``limit`` (the maximum pull).
        pulled: Pull at the stop, both arms' travel apart by the encoders, m.
        stop_time: Simulated time of the stop, s.
        stop_force: Per arm, the rule's filtered force at the stop, N.
        trace: One dict per control tick from the first bias reading to the end of the hold:
            ``t`` (s), ``phase`` (``bias``, ``pull``, ``hold``), ``pulled`` (m), ``f`` (per arm,
            bias-compensated force magnitude of the noisy reading, N), ``f_bar`` (per arm, the
            rule's filtered force, N), plus whatever ``observe`` returned.
    """

    reason: str
    pulled: float
    stop_time: float
    stop_force: dict[str, float]
    trace: list[dict[str, Any]] = field(default_factory=list)


def pull_direction(p_left: np.ndarray, p_right: np.ndarray) -> np.ndarray:
    """(3,) unit horizontal direction from the left to the right gripper (eq. 1).

    Raises:
        SpecError: the grippers are (horizontally) at the same place.
    """
    h = np.asarray(p_right, float) - np.asarray(p_left, float)
    h[2] = 0.0
    n = float(np.linalg.norm(h))
    if n < 1e-6:
        raise SpecError("stretch", "the two grippers are at the same horizontal place")
    return h / n


def stretch(
    arms: DualArm,
    rule: StopRule,
    cfg: StretchCfg | None = None,
    observe: Callable[[], dict[str, Any]] | None = None,
) -> StretchResult:
    """Pull the held cable apart until ``rule`` stops, then hold.

    Args:
        arms: Both arms, each holding the cable, lifted.
        rule: A fresh stop rule (:func:`~cablesort.control.straighten.make_rule`); it is reset here.
        cfg: Stretch settings.
        observe: Called every control tick; its dict is merged into the trace (for the
            benchmark's physical measurements; the rule never sees it).
    """
    cfg = cfg or StretchCfg()
    cfg.validate()
    look = observe or dict
    trace: list[dict[str, Any]] = []
    sides = ("left", "right")

    def log(phase: str, pulled: float, reads: dict[str, np.ndarray]) -> None:
        trace.append(
            {
                "t": round(arms.world.time, 4),
                "phase": phase,
                "pulled": round(pulled, 5),
                "f": {a: round(rule.magnitude(a, reads[a]), 3) for a in sides},
                "f_bar": {a: round(rule.filtered[a], 3) for a in sides},
                **look(),
            }
        )

    # bias: the arms at rest, one reading per tick
    bias: dict[str, list[np.ndarray]] = {a: [] for a in sides}
    for _ in range(cfg.bias_reads):
        arms.hold(arms.cfg.control_dt)
        for a in sides:
            bias[a].append(arms.wrench(a)[:3])
    rule.reset({a: np.array(b) for a, b in bias.items()})
    start = {a: arms.ik.tcp(a) for a in sides}
    d = pull_direction(start["left"][0], start["right"][0])
    sep0 = float(np.linalg.norm((arms.tcp("right")[0] - arms.tcp("left")[0])[:2]))
    step = cfg.speed * arms.cfg.control_dt
    cmd = {a: start[a][0].copy() for a in sides}
    pulled, k = 0.0, 0
    while True:
        k += 1
        travel = min(k * step, cfg.max_pull / 2)
        cmd = {"left": start["left"][0] - d * travel, "right": start["right"][0] + d * travel}
        arms.tick({a: (cmd[a], start[a][1]) for a in sides})
        reads = {a: arms.wrench(a) for a in sides}
        # how far the grippers have moved apart, by the encoders (forward kinematics)
        pulled = float(np.linalg.norm((arms.tcp("right")[0] - arms.tcp("left")[0])[:2])) - sep0
        stop = rule.update(reads, pulled, cfg.max_pull)
        log("pull", pulled, reads)
        if stop:
            break
        if k * step > cfg.max_pull / 2 + 0.02:  # the encoders never reached the limit
            rule.reason = "limit"
            break
    result = StretchResult(rule.reason, pulled, arms.world.time, dict(rule.filtered), trace)
    # hold where the arms are commanded now
    for _ in range(max(0, int(round(cfg.hold / arms.cfg.control_dt)))):
        arms.tick({a: (cmd[a], start[a][1]) for a in sides})
        log("hold", pulled, {a: arms.wrench(a) for a in sides})
    return result
