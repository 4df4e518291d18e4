"""Named system configurations (Table IV's rows): which masks, which pad, which stop rule.

A :class:`Preset` is the whole system's choice set, everything else held fixed: the same scenes,
the same error-model draws (one per scene seed) and the same grasp planner for every preset, so
that two rows differ only in what their names say. ``oracle`` plans on the true masks: it
separates perception from manipulation.

Example::

    from cablesort.presets import get_preset
    p = get_preset("full")
    cfg = p.episode_cfg()          # an EpisodeCfg for cablesort.episode.run_episode
    seg = p.segmenter()            # None for the oracle
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from cablesort.errors import SpecError

__all__ = ["Preset", "PRESETS", "get_preset", "DEFAULT_MODEL"]

DEFAULT_MODEL = "fastseg"  # the shipped checkpoint (src/cablesort/models/fastseg.pt)


@dataclass(frozen=True)
class Preset:
    """One system configuration.

    Attributes:
        name: Its name (a key of :data:`PRESETS`).
        masks: ``gt`` (the true masks: the oracle) or a registered segmenter name, run with
            ``checkpoint`` on the rendered camera image.
        pad: Fingertip pad: ``eagle_claw`` (the paper's hook pad) or ``flat`` (the gripper's
            native pad).
        rule: Stop rule of the stretch (:data:`cablesort.straightening.RULES`).
        errors: Perception-to-action error preset (``realistic``: calibration, table height,
            TCP offset and F/T noise, drawn once per scene seed).
        checkpoint: Segmenter checkpoint (None: the shipped one).
        about: One line on what the row isolates.
    """

    name: str
    masks: str = DEFAULT_MODEL
    pad: str = "eagle_claw"
    rule: str = "force_jump"
    errors: str = "realistic"
    checkpoint: str | None = None
    about: str = ""

    def validate(self) -> Preset:
        """Check pad, rule and error preset (not the segmenter: :meth:`segmenter` builds it).

        Raises:
            SpecError: an unknown pad, rule or error preset.
        """
        from cablesort.error_model import error_preset
        from cablesort.sim.gripper import GripperCfg
        from cablesort.straightening import RULES

        GripperCfg(pad=self.pad).validate()
        if self.rule not in RULES:
            raise SpecError(
                "preset", f"{self.name}: unknown stop rule {self.rule!r}; one of {RULES}"
            )
        error_preset(self.errors)
        return self

    def segmenter(self) -> Any:
        """The segmenter (built once per process), None for ``gt``.

        Raises:
            SpecError: an unknown model, a missing checkpoint or a missing optional
                dependency (``ultralytics`` for ``yolov8-seg``).
        """
        from cablesort.bench.trials import cached_segmenter

        try:
            return cached_segmenter(self.masks, self.checkpoint)
        except ImportError as e:
            raise SpecError("preset", f"{self.name} needs {self.masks}: {e}") from e

    def straighten_cfg(self, **overrides: Any) -> Any:
        """A :class:`~cablesort.straightening.StraightenCfg` with this pad."""
        from cablesort.straightening import StraightenCfg

        return StraightenCfg(pad=self.pad, **overrides)

    def episode_cfg(self, **overrides: Any) -> Any:
        """An :class:`~cablesort.episode.EpisodeCfg` with this rule, pad and errors."""
        from cablesort.episode import EpisodeCfg

        return EpisodeCfg(
            rule=self.rule, errors=self.errors, straighten=self.straighten_cfg(), **overrides
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready fields."""
        return dataclasses.asdict(self)


PRESETS: dict[str, Preset] = {
    p.name: p
    for p in (
        Preset("full", about="the system: shipped fastseg, eagle-claw pad, force jump"),
        Preset("native_pad", pad="flat", about="the gripper's flat pad instead of the hook"),
        Preset("fixed_distance", rule="fixed_distance", about="stop after a fixed pull"),
        Preset("fixed_force", rule="fixed_force", about="stop at a fixed force"),
        Preset("yolo", masks="yolov8-seg", about="YOLOv8-seg masks (needs cablesort[yolo])"),
        Preset("mask2former", masks="mask2former", about="our Mask2Former's masks"),
        Preset("oracle", masks="gt", about="the true masks: perception taken out"),
    )
}


def get_preset(name: str) -> Preset:
    """The preset named ``name``.

    Raises:
        SpecError: an unknown name (listing the valid ones).
    """
    if name not in PRESETS:
        raise SpecError("--configs", f"unknown preset {name!r}; one of {', '.join(PRESETS)}")
    return PRESETS[name]
