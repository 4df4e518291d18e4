"""Resumable per-seed trial files shared by the robot benches (Table I, Table III).

A bench appends one JSON line per trial as it ends; :func:`run_seed_jobs` reads what is already
in the file, runs only the seeds that still miss a row, in worker processes when asked, and turns
a job that raised into failed rows instead of stopping the run.
"""

from __future__ import annotations

import json
import multiprocessing as mp
from collections.abc import Callable, Hashable
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

__all__ = ["load_rows", "run_seed_jobs", "cached_segmenter"]

Row = dict[str, Any]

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


def load_rows(path: Path, key: Callable[[Row], Hashable]) -> dict[Hashable, Row]:
    """Rows already in a JSONL file, by ``key``; a line cut off by an interruption is skipped."""
    done: dict[Hashable, Row] = {}
    if path.exists():
        for line in path.read_text().splitlines():
            try:
                r = json.loads(line)
                done[key(r)] = r
            except (ValueError, KeyError):
                continue
    return done


def run_seed_jobs(
    path: Path,
    seeds: list[int],
    variants: tuple[str, ...],
    key: Callable[[Row], Hashable],
    job: Callable[..., list[Row]],
    args: tuple[Any, ...],
    failed: Callable[[int, str, str], Row],
    workers: int = 1,
    progress: bool = True,
    desc: str = "trials",
) -> dict[Hashable, Row]:
    """Run ``job(seed, *args)`` for every seed missing a row for some variant; append its rows.

    Args:
        path: The bench's JSONL file (appended to).
        seeds: Scene seeds.
        variants: What each seed is run for (pads, stop rules); ``key(row) == (seed, variant)``.
        key: A row's identity.
        job: Picklable function returning one row per variant.
        args: Its further arguments.
        failed: ``failed(seed, variant, message)``: the row of a job that raised.
        workers: Processes (1: in this process).
        progress: Show a progress bar.
        desc: Its label.

    Returns:
        Every row now in the file, by key.
    """
    from tqdm import tqdm

    done = load_rows(path, key)
    todo = [s for s in seeds if any((s, v) not in done for v in variants)]
    bar = tqdm(total=len(todo), desc=desc, unit="scene", disable=not progress)
    with open(path, "a") as f:

        def write(rows: list[Row]) -> None:
            for r in rows:
                if key(r) not in done:
                    done[key(r)] = r
                    f.write(json.dumps(r) + "\n")
            f.flush()
            bar.update()

        if workers == 1:
            for s in todo:
                write(job(s, *args))
        else:
            with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) as pool:
                futs = {pool.submit(job, s, *args): s for s in todo}
                for fu in as_completed(futs):
                    try:
                        write(fu.result())
                    except Exception as e:  # a crashed worker must not lose the others' results
                        write([failed(futs[fu], v, f"error: {e}") for v in variants])
    bar.close()
    return done
