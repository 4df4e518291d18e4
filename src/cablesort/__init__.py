"""CableSort: force-guided dual-arm sorting of stacked cables in MuJoCo."""

import os as _os

# Headless rendering: must be chosen before mujoco is first imported.
_os.environ.setdefault("MUJOCO_GL", "egl")

# ruff: noqa: E402

from cablesort.errors import CableSortError, OutputError, SimulationUnstable, SpecError
from cablesort.sim import CameraSpec, SceneCfg, SceneSpec, World, sample_scene

__version__ = "0.26.0"

__all__ = [
    "CableSortError",
    "CameraSpec",
    "OutputError",
    "SceneCfg",
    "SceneSpec",
    "SimulationUnstable",
    "SpecError",
    "World",
    "sample_scene",
    "__version__",
]
