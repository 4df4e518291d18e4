"""The shipped checkpoints, as package data (found the same from a checkout, an editable install
or a wheel). Their model card is ``README.md`` beside them."""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

__all__ = ["shipped_checkpoint"]


def shipped_checkpoint(name: str) -> Path:
    """Path of the checkpoint shipped for model ``name`` (``fastseg``, ``mask2former``,
    ``yolov8-seg``); it may be missing (a model without a shipped checkpoint)."""
    return Path(str(files(__name__) / f"{name}.pt"))
