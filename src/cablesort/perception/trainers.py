"""Which model trains with which adapter: the model-specific entry points of ``cablesort train``.

:mod:`cablesort.perception.train` is the loop and knows no model; each model's adapter lives
beside the model (:mod:`~cablesort.perception.fastseg_train`,
:mod:`~cablesort.perception.mask2former`; yolov8-seg trains with ultralytics' own trainer,
:mod:`~cablesort.perception.yolo`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from cablesort.errors import SpecError
from cablesort.perception.checkpoint import architecture, read_checkpoint
from cablesort.perception.train import TrainAdapter

__all__ = ["make_adapter", "init_arch"]


def make_adapter(
    model: str, model_cfg: Any = None, fg_loss: str = "dice", contact: float = 0.0
) -> TrainAdapter:
    """The training adapter of a model name (``fg_loss``: fastseg's foreground loss;
    ``contact``: the weight of its contact-zone embedding loss).

    Raises:
        SpecError: a model this loop cannot train.
    """
    if model == "fastseg":
        from cablesort.perception.fastseg_train import FastSegAdapter

        return FastSegAdapter(model_cfg, fg_loss, contact)
    if model == "mask2former":
        from cablesort.perception.mask2former import Mask2FormerAdapter

        return Mask2FormerAdapter(model_cfg)
    raise SpecError(
        "--model", f"cannot train {model!r} here; trainable: fastseg, mask2former, yolov8-seg"
    )


def init_arch(model: str, path: str | Path) -> Any:
    """The architecture (and inference settings) a checkpoint was trained with.

    Reads a model checkpoint's ``cfg`` or a run's ``last.pt``'s ``model_cfg``, so that
    ``--init CK`` rebuilds the network CK holds without repeating its architecture flags.

    Returns:
        A :class:`FastSegCfg` or ``Mask2FormerCfg``; ``None`` for a file without one (a
        ``last.pt`` written before runs recorded their architecture, bare weights): the
        architecture flags decide.

    Raises:
        SpecError: missing/unreadable file, or a checkpoint of another model.
    """
    if model == "fastseg":
        from cablesort.perception.fastseg import cfg_from_dict
    elif model == "mask2former":
        from cablesort.perception.mask2former import cfg_from_dict
    else:
        raise SpecError("--init", f"fastseg or mask2former only, not {model!r}")

    def use(ck: dict[str, Any]) -> Any:
        d = architecture(ck)
        if d is None:
            return None
        try:
            return cfg_from_dict(d)
        except (TypeError, KeyError):
            raise SpecError("--init", f"{path} is not a {model} checkpoint") from None

    return read_checkpoint(path, "--init", "cannot start from", use)
