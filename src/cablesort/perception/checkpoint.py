"""Torch checkpoints of the segmenters: atomic save, one-line-error load."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch

from cablesort.errors import SpecError

__all__ = ["save_checkpoint", "load_checkpoint"]


def save_checkpoint(path: Path, obj: dict[str, Any]) -> None:
    """``torch.save`` atomically (a crash never leaves a half-written checkpoint)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def load_checkpoint(
    path: str | Path, build: Callable[[dict[str, Any]], tuple[Any, torch.nn.Module]]
) -> tuple[Any, torch.nn.Module, dict[str, Any]]:
    """Load ``{"model", "cfg", "meta"}``: ``build(cfg dict) -> (cfg, net)``, then the weights.

    Returns:
        (cfg, net with the weights, meta).

    Raises:
        SpecError: missing or unreadable checkpoint (one line, naming ``--checkpoint``).
    """
    p = Path(path)
    if not p.is_file():
        raise SpecError("--checkpoint", f"no such file: {p}")
    try:
        ck = torch.load(p, map_location="cpu", weights_only=False)
        cfg, net = build(ck["cfg"])
        net.load_state_dict(ck["model"])
    except Exception as e:  # noqa: BLE001 - any corrupt file is one clear error
        raise SpecError("--checkpoint", f"cannot load {p}: {e}") from None
    return cfg, net, ck.get("meta", {})
