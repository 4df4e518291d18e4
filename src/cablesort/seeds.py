"""Seed ranges: the one place they are written down.

A scene seed picks a whole randomised scene (cables, table, camera, lights). Ranges are half-open
``[start, stop)``:

- tests: below 1000;
- training data (and anything tuned or designed: post-processing, pad geometry): 1000-8999;
- validation (Table II, the structure bench): 9000-9999;
- robot benchmarks (Tables I, III, IV): from 10000 up. When a benchmark run sends a design back
  to the drawing board, the re-evaluation runs on a fresh block (:data:`FRESH_BENCH_START`) and
  both are reported.
"""

from __future__ import annotations

__all__ = ["TEST_STOP", "SPLITS", "BENCH_SEED_START", "FRESH_BENCH_START", "is_eval_seed"]

TEST_STOP = 1000
SPLITS: dict[str, tuple[int, int]] = {"train": (1000, 9000), "val": (9000, 10000)}
BENCH_SEED_START = 10000
FRESH_BENCH_START = 20000


def is_eval_seed(seed: int) -> bool:
    """Is ``seed`` a validation or benchmark seed (never trained or tuned on)?"""
    return seed >= SPLITS["val"][0]
