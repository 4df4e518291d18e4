"""Keep freed large blocks in the process heap, so CPU inference does not page-fault them in again.

glibc's ``malloc`` serves every block above its *mmap threshold* (128 KiB at start) with a fresh
``mmap`` and gives it back to the kernel on ``free``. A segmenter's forward pass at 640×480
allocates and frees a dozen full-resolution feature maps (8 channels × 480 × 640 × 4 B = 9.8 MB
each) per image, so every one of them is page-faulted in anew: on the 2-core machine one 8→8
3×3 convolution at 640×480 took 12 ms inside the network against 4.7 ms when its buffer was
reused, and the whole forward pass 200 → 140 ms (1 thread). Raising the mmap and trim
thresholds (``mallopt``) makes ``free`` keep those blocks for the next image.

The change is process-wide and only about where memory comes from: no computed value changes.
The cost is that the process keeps its peak heap (for fastseg at 640×480, ~100 MB) instead of
returning it. Set ``CABLESORT_KEEP_HEAP=0`` to leave ``malloc`` as it is; on a C library other
than glibc nothing is done.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys

__all__ = ["keep_freed_heap"]

_M_TRIM_THRESHOLD = -1  # glibc <malloc.h>
_M_MMAP_THRESHOLD = -3
_THRESHOLD = 1 << 30  # bytes: larger blocks still get their own mmap
_done: bool | None = None


def keep_freed_heap() -> bool:
    """Raise glibc's mmap and trim thresholds once per process (see the module docstring).

    Returns:
        Whether the thresholds are raised (False: disabled by ``CABLESORT_KEEP_HEAP=0``, not
        Linux, or no glibc ``mallopt``).
    """
    global _done
    if _done is not None:
        return _done
    _done = False
    if os.environ.get("CABLESORT_KEEP_HEAP", "1") == "0" or not sys.platform.startswith("linux"):
        return _done
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # musl and others: no mallopt
        return _done
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    _done = bool(mallopt(_M_MMAP_THRESHOLD, _THRESHOLD)) and bool(
        mallopt(_M_TRIM_THRESHOLD, _THRESHOLD)
    )
    return _done
