"""One BLAS thread for the segmenters' small matrix work, so that idle BLAS threads do not spin
against the network's threads.

NumPy, SciPy and OpenCV each load their own OpenBLAS, each with one thread per core. After a
call that ran on several threads, OpenBLAS keeps its worker threads spinning for a while
(busy-waiting for the next call) rather than sleeping. The post-processing of ``+geo`` makes
such calls (the SVDs of the colour and embedding splits, over the pixels of an instance: a few
thousand rows of 3–6 columns, work that needs no second thread), and the next image's forward
pass then shares the two cores with spinning BLAS workers: on the 2-core machine, 40 ``classic``
val images in one process, rounds alternating, ``fastseg+geo`` took 137 ms per image with the
BLAS defaults and 92 ms with one BLAS thread (the network part 74 → 43 ms), plain ``fastseg``
64 ms either way. The torch convolutions do not use these libraries (oneDNN, on torch's own
OpenMP threads), so the network is untouched and no computed value changes.

:func:`limit_blas_threads` sets every loaded BLAS library to one thread with ``threadpoolctl``,
once per process, the first time a segmenter is built. It is process-wide, like
:func:`cablesort.perception.heap.keep_freed_heap`; ``CABLESORT_BLAS_THREADS=N`` asks for N
threads instead, and ``CABLESORT_BLAS_THREADS=0`` leaves the libraries as they are.
"""

from __future__ import annotations

import os

from cablesort.errors import SpecError

__all__ = ["limit_blas_threads"]

_done: int | None = None


def limit_blas_threads() -> int:
    """Limit NumPy's, SciPy's and OpenCV's BLAS to one thread (see the module docstring), once.

    The three libraries are imported first, so that each BLAS they bring is loaded and limited.

    Returns:
        The thread limit set (0: none, by ``CABLESORT_BLAS_THREADS=0``).

    Raises:
        SpecError: ``CABLESORT_BLAS_THREADS`` is not a whole number >= 0.
    """
    global _done
    if _done is not None:
        return _done
    raw = os.environ.get("CABLESORT_BLAS_THREADS", "1").strip()
    if not raw.isdigit():
        raise SpecError("CABLESORT_BLAS_THREADS", f"a whole number >= 0, got {raw!r}")
    n = int(raw)
    if n > 0:
        import cv2  # noqa: F401  (each of these loads its own OpenBLAS)
        import numpy  # noqa: F401
        import scipy.linalg  # noqa: F401
        from threadpoolctl import threadpool_limits

        threadpool_limits(limits=n, user_api="blas")
    _done = n
    return _done
