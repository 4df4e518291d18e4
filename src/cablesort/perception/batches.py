"""The training loop's batches: drawn per step from the step's own seed, made in worker
processes when asked.

Step ``s`` draws its images and augments them with ``numpy.random.default_rng([seed, s])``, so
its batch is the same whether it is made in this process or in any worker, and a resumed run
sees the batches an uninterrupted one would. With ``workers`` > 0 a
:class:`torch.utils.data.DataLoader` makes them ahead in that many processes (worker ``w`` makes
the steps ``w, w + workers, ...``; the loader hands them back in step order), so reading,
decoding and augmenting images runs beside the network's step instead of before it: on a GPU
the loop is otherwise bound by them, and on a CPU with a core to spare they take about 15 % of
a one-thread step (160 ms of a batch of four 640 x 480 images here).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import torch

__all__ = ["step_rng", "step_batches"]

MakeBatch = Callable[[list, np.random.Generator], Any]
"""``(items, rng) -> batch``: an adapter's ``batch`` with the training settings bound."""


def step_rng(seed: int, step: int) -> np.random.Generator:
    """The generator of one step's draw and augmentation."""
    return np.random.default_rng([seed, step])


def _draw(
    make: MakeBatch, items: list, probs: np.ndarray | None, batch: int, seed: int, step: int
) -> Any:
    rng = step_rng(seed, step)
    few = len(items) < batch or probs is not None
    pick = rng.choice(len(items), size=batch, replace=few, p=probs)
    return make([items[i] for i in pick], rng)


class _Steps(torch.utils.data.IterableDataset):
    """Batches of the steps ``[start, stop)``, split among the loader's workers."""

    def __init__(self, make: MakeBatch, items, probs, batch: int, seed: int, start: int, stop: int):
        super().__init__()
        self.args = (make, items, probs, batch, seed)
        self.start, self.stop = start, stop

    def __iter__(self) -> Iterator[Any]:
        info = torch.utils.data.get_worker_info()
        k, n = (0, 1) if info is None else (info.id, info.num_workers)
        for s in range(self.start + k, self.stop, n):
            yield _draw(*self.args, s)


def step_batches(
    make: MakeBatch,
    items: list,
    probs: np.ndarray | None,
    batch: int,
    seed: int,
    start: int,
    stop: int,
    workers: int = 0,
) -> Iterator[Any]:
    """The batches of steps ``start .. stop - 1``, in order.

    Args:
        make: Builds one batch from its items and the step's generator (CPU tensors; in a
            worker it must not touch a GPU).
        items: The training items drawn from.
        probs: Each item's draw probability (None: uniform, without replacement in a batch).
        batch: Items per step.
        seed: The run's seed.
        start, stop: The steps.
        workers: Processes that make batches ahead (0: each one here, when it is needed).
    """
    if workers <= 0:
        return (_draw(make, items, probs, batch, seed, s) for s in range(start, stop))
    loader = torch.utils.data.DataLoader(
        _Steps(make, items, probs, batch, seed, start, stop),
        batch_size=None,
        num_workers=workers,
        prefetch_factor=2,
    )
    return iter(loader)
