"""Benchmarks: one module per paper table, plus speed benches. Seeds: :mod:`cablesort.seeds`."""

from cablesort.seeds import BENCH_SEED_START

__all__ = ["BENCH_SEED_START"]
