"""What the robot benches share besides the runner (:mod:`cablesort.bench.runner`): one
segmenter per worker process."""

from __future__ import annotations

from typing import Any

from cablesort.bench.runner import load_rows, run_seed_jobs

__all__ = ["load_rows", "run_seed_jobs", "cached_segmenter"]

_SEGMENTERS: dict[tuple[str, str | None], Any] = {}  # one per worker process and model


def cached_segmenter(masks: str, checkpoint: str | None) -> Any:
    """The segmenter named ``masks`` (None for ``gt``: the true masks), built once per process
    and checkpoint.

    Raises:
        SpecError: an unknown model or a missing checkpoint.
    """
    if masks == "gt":
        return None
    if (masks, checkpoint) not in _SEGMENTERS:
        from cablesort.perception.segmenter import get_segmenter

        _SEGMENTERS[masks, checkpoint] = get_segmenter(masks, checkpoint)
    return _SEGMENTERS[masks, checkpoint]
