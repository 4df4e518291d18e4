"""Toy jobs for the runner tests (a module of its own so spawned workers can import them)."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path


def ok(seed: int, pause: float = 0.05) -> list[dict]:
    time.sleep(pause)
    return [{"seed": seed, "v": "a", "pid": os.getpid()}, {"seed": seed, "v": "b"}]


def raises_on_3(seed: int) -> list[dict]:
    if seed == 3:
        raise RuntimeError("a bug in trial 3")
    return ok(seed, 0.0)


def killed_once(seed: int, marker_dir: str) -> list[dict]:
    """Seed 2's worker is killed (SIGKILL) the first time it runs it."""
    marker = Path(marker_dir) / f"{seed}.ran"
    if seed == 2 and not marker.exists():
        marker.write_text("x")
        os.kill(os.getpid(), signal.SIGKILL)
    return ok(seed, 0.05)


def slow_on_1(seed: int) -> list[dict]:
    time.sleep(60 if seed == 1 else 0.05)
    return ok(seed, 0.0)
