"""Torch checkpoints of the segmenters: atomic save, one-line-error load."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import torch

from cablesort.errors import SpecError

__all__ = ["save_checkpoint", "load_checkpoint", "read_checkpoint", "architecture"]

T = TypeVar("T")


def save_checkpoint(path: Path, obj: dict[str, Any]) -> None:
    """``torch.save`` atomically (a crash never leaves a half-written checkpoint)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def read_checkpoint(
    path: str | Path, flag: str, fail: str, use: Callable[[dict[str, Any]], T]
) -> T:
    """``use(torch.load(path))``, with every failure one line naming ``flag``.

    Args:
        path: Checkpoint file.
        flag: The option the path came from (``--checkpoint``, ``--init``).
        fail: What failed, for the message (``"cannot load"`` → ``cannot load PATH: why``).
        use: What to do with the loaded dict (build a net, load weights).

    Raises:
        SpecError: a missing file, or any error while loading or using it.
    """
    p = Path(path)
    if not p.is_file():
        raise SpecError(flag, f"no such file: {p}")
    try:
        return use(torch.load(p, map_location="cpu", weights_only=False))
    except SpecError:
        raise
    except Exception as e:  # noqa: BLE001 - any corrupt file is one clear error
        raise SpecError(flag, f"{fail} {p}: {e}") from None


def _is_run_state(ck: dict[str, Any]) -> bool:
    """A training run's ``last.pt`` (it carries the optimiser's state), not a model file."""
    return "opt" in ck


def architecture(ck: dict[str, Any]) -> dict[str, Any] | None:
    """The architecture dict of a loaded checkpoint: a model checkpoint's ``cfg``, or a training
    run's ``last.pt``'s ``model_cfg`` (its ``cfg`` holds the training settings); None when the
    file records none (a ``last.pt`` from before runs recorded their architecture)."""
    return ck.get("model_cfg") if _is_run_state(ck) else ck.get("cfg")


def load_checkpoint(
    path: str | Path, build: Callable[[dict[str, Any]], tuple[Any, torch.nn.Module]]
) -> tuple[Any, torch.nn.Module, dict[str, Any]]:
    """Load ``{"model", "cfg", "meta"}``: ``build(cfg dict) -> (cfg, net)``, then the weights.

    A training run's ``RUN/last.pt`` loads too: its architecture is ``model_cfg`` (its ``cfg``
    holds the training settings), so the last step of a run can be scored like its best.

    Returns:
        (cfg, net with the weights, meta).

    Raises:
        SpecError: missing or unreadable checkpoint, or a ``last.pt`` written before runs
            recorded their architecture (one line, naming ``--checkpoint``).
    """

    def use(ck: dict[str, Any]) -> tuple[Any, torch.nn.Module, dict[str, Any]]:
        arch = architecture(ck)
        if arch is None and _is_run_state(ck):
            raise SpecError("--checkpoint", f"{path} is a run's last.pt without its architecture")
        cfg, net = build(arch)
        net.load_state_dict(ck["model"])
        return cfg, net, ck.get("meta", {})

    return read_checkpoint(path, "--checkpoint", "cannot load", use)
