"""Shared fixtures. Tests only use seeds < 1000 (cablesort.seeds.TEST_STOP)."""

from __future__ import annotations

import pytest

import cablesort  # noqa: F401  (selects headless EGL before mujoco is imported)
from cablesort.dataset.sample import Sample, render_sample

TEST_SEEDS = (3, 5, 11)


@pytest.fixture(scope="session")
def samples() -> dict[int, Sample]:
    """A few settled, rendered scenes, shared by the dataset tests."""
    return {s: render_sample(s) for s in TEST_SEEDS}
