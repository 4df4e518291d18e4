"""Stop rules for straightening: when to stop pulling a lifted cable apart.

Each rule sees only what a real controller has: both wrists' noisy force readings at the
control rate and how far its own arms have pulled (from the joint encoders). All three share one
interface (:class:`StopRule`): :meth:`~StopRule.reset` with the bias readings taken while the
arms stand still before the pull, then :meth:`~StopRule.update` once per control tick until it
returns True.

- ``force_jump`` (the paper's eqs. 2-3): per arm the bias ``b`` is the mean of the bias readings,
  ``f_t = ||F_t - b||``, filtered by an exponential moving average
  ``f̄_t = α f_t + (1 - α) f̄_{t-1}``; it stops when both arms' increments
  ``Δf̄_t = f̄_t - f̄_{t-1}`` exceed ``tau`` in the same tick (the bilateral condition rejects a
  one-arm contact artefact).
- ``fixed_distance``: stops after a preset pull (the sum of both arms' travel).
- ``fixed_force``: stops when both filtered forces exceed ``force``.

Every rule also stops at the stretch's maximum pull (the caller's limit, the same for all rules);
:attr:`StopRule.reason` says which. Values of ``alpha``, ``tau``, ``distance`` and ``force`` were
chosen on development seeds (< 10000) before any benchmark ran (``docs/straightening.md``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cablesort.errors import SpecError

__all__ = [
    "ForceJumpCfg",
    "FixedDistanceCfg",
    "FixedForceCfg",
    "StopRule",
    "ForceJump",
    "FixedDistance",
    "FixedForce",
    "STOP_RULES",
    "make_rule",
    "RuleCfgs",
    "replay",
]


@dataclass(frozen=True)
class ForceJumpCfg:
    """The force-jump rule.

    Attributes:
        alpha: EMA smoothing coefficient in (0, 1].
        tau: Threshold on the per-tick increment of the filtered force, N per control tick
            (at 100 Hz, 0.15 N per tick is a rise of 15 N/s, 0.75 N per mm of pull at the
            stretch's 20 mm/s).
    """

    alpha: float = 0.3
    tau: float = 0.15


@dataclass(frozen=True)
class FixedDistanceCfg:
    """The fixed-distance baseline.

    Attributes:
        distance: Pull (m), the sum of both arms' travel apart.
    """

    distance: float = 0.002


@dataclass(frozen=True)
class FixedForceCfg:
    """The fixed-force baseline.

    Attributes:
        alpha: EMA smoothing coefficient in (0, 1].
        force: Both filtered bias-compensated forces above this stop the pull, N.
    """

    alpha: float = 0.3
    force: float = 5.0


class StopRule:
    """Interface of a stop rule (see the module docstring).

    Attributes:
        name: Registry name.
        reason: ``running`` until it stops; then ``event`` (its own condition) or ``limit``.
        filtered: Per arm (``left``, ``right``), the latest filtered force, N (0 for rules that
            do not filter).
    """

    name = "rule"

    def __init__(self) -> None:
        self.reason = "running"
        self.filtered = {"left": 0.0, "right": 0.0}
        self._bias = {"left": np.zeros(3), "right": np.zeros(3)}

    def reset(self, bias_reads: dict[str, np.ndarray]) -> None:
        """Start a pull.

        Args:
            bias_reads: Per arm, (N, 3) force readings (N) taken at rest before the pull.
        """
        self.reason = "running"
        self._bias = {
            a: np.asarray(r, float).reshape(-1, 3).mean(axis=0) for a, r in bias_reads.items()
        }
        self.filtered = dict.fromkeys(self._bias, 0.0)

    def magnitude(self, arm: str, force: np.ndarray) -> float:
        """Bias-compensated force magnitude ``||F - b||`` of one arm, N."""
        return float(np.linalg.norm(np.asarray(force, float)[:3] - self._bias[arm]))

    def update(self, forces: dict[str, np.ndarray], pulled: float, limit: float) -> bool:
        """One control tick.

        Args:
            forces: Per arm, the (>= 3,) wrist force reading, N (its first three entries).
            pulled: How far the arms have pulled apart so far (both arms' travel), m.
            limit: The stretch's maximum pull, m.

        Returns:
            True to stop (``reason`` says why).
        """
        if self._event(forces, pulled):
            self.reason = "event"
            return True
        if pulled >= limit - 1e-9:
            self.reason = "limit"
            return True
        return False

    def _event(self, forces: dict[str, np.ndarray], pulled: float) -> bool:
        raise NotImplementedError


class _Filtered(StopRule):
    """A rule that keeps an EMA of each arm's bias-compensated force magnitude."""

    def __init__(self, alpha: float) -> None:
        super().__init__()
        if not 0 < alpha <= 1:
            raise SpecError("alpha", f"must be in (0, 1], got {alpha!r}")
        self.alpha = alpha
        self._started = False

    def reset(self, bias_reads: dict[str, np.ndarray]) -> None:
        super().reset(bias_reads)
        self._started = False

    def _filter(self, forces: dict[str, np.ndarray]) -> dict[str, float]:
        """Update the EMAs; returns the increments ``Δf̄`` (0 on the first tick)."""
        inc = {}
        for a, F in forces.items():
            f = self.magnitude(a, F)
            prev = self.filtered[a]
            self.filtered[a] = f if not self._started else self.alpha * f + (1 - self.alpha) * prev
            inc[a] = self.filtered[a] - prev if self._started else 0.0
        self._started = True
        return inc


class ForceJump(_Filtered):
    """The paper's bilateral force-jump rule (eqs. 2-3)."""

    name = "force_jump"

    def __init__(self, cfg: ForceJumpCfg | None = None) -> None:
        self.cfg = cfg or ForceJumpCfg()
        if self.cfg.tau <= 0:
            raise SpecError("tau", f"must be > 0 N, got {self.cfg.tau!r}")
        super().__init__(self.cfg.alpha)

    def _event(self, forces: dict[str, np.ndarray], pulled: float) -> bool:
        inc = self._filter(forces)
        return all(v > self.cfg.tau for v in inc.values())


class FixedDistance(StopRule):
    """Stop after a preset pull."""

    name = "fixed_distance"

    def __init__(self, cfg: FixedDistanceCfg | None = None) -> None:
        super().__init__()
        self.cfg = cfg or FixedDistanceCfg()
        if self.cfg.distance <= 0:
            raise SpecError("distance", f"must be > 0 m, got {self.cfg.distance!r}")

    def _event(self, forces: dict[str, np.ndarray], pulled: float) -> bool:
        for a, F in forces.items():
            self.filtered[a] = self.magnitude(a, F)
        return pulled >= self.cfg.distance - 1e-9


class FixedForce(_Filtered):
    """Stop when both filtered forces exceed a preset force."""

    name = "fixed_force"

    def __init__(self, cfg: FixedForceCfg | None = None) -> None:
        self.cfg = cfg or FixedForceCfg()
        if self.cfg.force <= 0:
            raise SpecError("force", f"must be > 0 N, got {self.cfg.force!r}")
        super().__init__(self.cfg.alpha)

    def _event(self, forces: dict[str, np.ndarray], pulled: float) -> bool:
        self._filter(forces)
        return all(v > self.cfg.force for v in self.filtered.values())


STOP_RULES: dict[str, type[StopRule]] = {
    "fixed_distance": FixedDistance,
    "fixed_force": FixedForce,
    "force_jump": ForceJump,
}
"""Registered stop rules, by name."""


@dataclass(frozen=True)
class RuleCfgs:
    """One configuration per rule (what :func:`make_rule` builds them with)."""

    force_jump: ForceJumpCfg = field(default_factory=ForceJumpCfg)
    fixed_distance: FixedDistanceCfg = field(default_factory=FixedDistanceCfg)
    fixed_force: FixedForceCfg = field(default_factory=FixedForceCfg)


def make_rule(name: str, cfgs: RuleCfgs | None = None) -> StopRule:
    """A fresh stop rule by name.

    Raises:
        SpecError: an unknown name (the message lists the valid ones).
    """
    if name not in STOP_RULES:
        raise SpecError("rule", f"unknown stop rule {name!r}; one of {', '.join(STOP_RULES)}")
    return STOP_RULES[name](getattr(cfgs or RuleCfgs(), name))


def replay(rule: StopRule, trace: dict[str, Any], limit: float) -> int:
    """Run a stop rule over a recorded pull; the index of the tick it stops at.

    A rule is causal and every rule sees the same readings until it stops (the same physics and
    noise stream from the same lifted state), so replaying it on a longer pull's trace gives
    the tick where it would have stopped: this is how the settings were chosen on development
    seeds (``docs/straightening.md``).

    Args:
        rule: A fresh rule.
        trace: Columns of a Table III row's ``trace``: ``f_left`` / ``f_right`` (the
            bias-compensated force magnitudes, N) and ``pulled`` (mm), per tick of the pull.
        limit: Maximum pull, m.

    Returns:
        The stop tick; the last tick of the pull if it never stops.
    """
    n = int(trace.get("hold_from", len(trace["pulled"])))
    rule.reset({"left": np.zeros((1, 3)), "right": np.zeros((1, 3))})  # f is compensated
    for k in range(n):
        reads = {a: np.array([0.0, 0.0, trace[f"f_{a}"][k]]) for a in ("left", "right")}
        if rule.update(reads, trace["pulled"][k] / 1000.0, limit):
            return k
    return n - 1
