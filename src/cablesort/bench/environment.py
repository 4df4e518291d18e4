"""What a benchmark ran on: the CPU, Python and the versions of the packages behind its numbers.

Physics episodes are deterministic for one build of MuJoCo, numpy and the rest on one CPU, but
not across them: between 2026-12-15 and 2026-12-16 the demo episode of scene 2 changed with
nothing in our code changed. Every benchmark summary therefore carries
``environment()`` beside its numbers, so that a result can be matched to the environment it
came from (``cablesort report`` shows it).
"""

from __future__ import annotations

import os
import platform
from functools import lru_cache
from importlib import metadata
from typing import Any

__all__ = [
    "PACKAGES",
    "cpu_model",
    "cpu_simd",
    "environment",
    "hardware",
    "shipped_weights",
    "torch_threads",
]

PACKAGES = (
    "cablesort",
    "mujoco",
    "numpy",
    "scipy",
    "opencv-python-headless",
    "scikit-image",
    "torch",
    "mink",
    "daqp",
    "qpsolvers",
    "pycocotools",
)
"""Distributions whose versions a summary records (absent ones are left out)."""


@lru_cache(maxsize=1)
def cpu_model() -> str:
    """The CPU's model name (Linux ``/proc/cpuinfo``; elsewhere ``platform.processor()``)."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def hardware(threads: int | None = None) -> str:
    """One line for a summary's ``hardware`` field, e.g. ``"AMD EPYC, 2 cores, 2 threads"``."""
    line = f"{cpu_model()}, {os.cpu_count()} cores"
    return line if threads is None else f"{line}, {threads} threads"


def torch_threads() -> int:
    """torch's intra-op CPU threads (1 without torch)."""
    try:
        import torch
    except ImportError:
        return 1
    return torch.get_num_threads()


@lru_cache(maxsize=1)
def _versions() -> dict[str, str]:
    import cablesort

    out = {"cablesort": cablesort.__version__}  # the code that runs, not the install's record
    for name in (p for p in PACKAGES if p != "cablesort"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return out


def cpu_simd() -> list[str]:
    """The SIMD extensions among AVX2, FMA3, AVX512F, AVX512_SKX that numpy found on this CPU
    and dispatches its kernels to (numpy's own record; empty where it has none)."""
    try:
        from numpy._core._multiarray_umath import __cpu_features__ as found
    except ImportError:
        return []
    return [k for k in ("AVX2", "FMA3", "AVX512F", "AVX512_SKX") if found.get(k)]


@lru_cache(maxsize=1)
def _weights() -> tuple[tuple[str, str], ...]:
    import hashlib

    from cablesort.models import shipped_checkpoint

    root = shipped_checkpoint("fastseg").parent
    out = []
    for p in sorted(root.iterdir()):
        if p.suffix in (".pt", ".json") and p.is_file():
            h = hashlib.sha256()
            with open(p, "rb") as f:
                for block in iter(lambda: f.read(1 << 20), b""):
                    h.update(block)
            out.append((p.name, h.hexdigest()[:12]))
    return tuple(out)


def shipped_weights() -> dict[str, str]:
    """The files shipped in ``cablesort/models`` (checkpoints, the pairing model), each with the
    first 12 hex digits of its SHA-256: which weights a result was made with, when a shipped
    file changes between versions (``fastseg-mono.pt`` in 0.24.0) and a summary says only
    "the shipped checkpoint". Read once per process (about 0.1 s for the 30 MB)."""
    return dict(_weights())


def environment() -> dict[str, Any]:
    """JSON-ready description of this machine, its packages and the shipped weights.

    Returns:
        ``{"cpu": model name, "cores": logical CPUs, "simd": numpy's dispatch targets found
        (:func:`cpu_simd`), "machine": e.g. "x86_64", "os": e.g. "Linux-6.1-...", "python":
        "3.11.2", "packages": {distribution: version}, "weights": {file: sha256 prefix}
        (:func:`shipped_weights`)}``.
    """
    return {
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "simd": cpu_simd(),
        "machine": platform.machine(),
        "os": platform.platform(terse=True),
        "python": platform.python_version(),
        "packages": dict(_versions()),
        "weights": shipped_weights(),
    }
