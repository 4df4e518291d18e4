"""``cablesort bench seg-speed``: where a segmenter's time per image goes.

Table II gives one FPS per model, measured between reading and scoring images. Here only the
segmenter runs, on images read beforehand, and its time is split into stages: every layer of a
suffixed model (``fastseg+geo+chains`` is ``fastseg`` inside ``+geo`` inside ``+chains``) is
timed on its own, and for ``fastseg`` the network (:meth:`FastSeg.raw`: resize, forward pass,
sigmoid) apart from its post-processing (grouping the embeddings, the junction split, the
small-piece joins). The models run in turns, a round of all images each, so that a shared
machine's slow spells fall on every model alike; each model's figures are those of its median
round (by total time). Speeds differ up to 3x between machines: compare models measured in one
run.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from cablesort.bench.environment import environment, hardware, torch_threads
from cablesort.errors import SpecError
from cablesort.io import atomic_write_json, ensure_writable_dir, read_rgb

__all__ = ["bench_seg_speed", "format_seg_speed", "pipeline_order", "stage_layers"]


def stage_layers(seg: Any) -> list[tuple[str, Any, str]]:
    """The timed stages of a segmenter, innermost first: (stage name, object, method name).

    A wrapper (an object with ``inner``, as :data:`cablesort.perception.segmenter.WRAPPERS`
    builds) is the stage ``+suffix`` (its ``predict`` less its inner model's); a model with a
    ``raw`` method (fastseg) is the stages ``network`` (``raw``) and ``<name> post`` (the rest of
    its ``predict``); any other model is one stage, its name."""
    chain = []
    while hasattr(seg, "inner"):
        chain.append(seg)
        seg = seg.inner
    base = seg
    stages: list[tuple[str, Any, str]] = []
    if callable(getattr(base, "raw", None)):
        stages += [("network", base, "raw"), (f"{base.name} post", base, "predict")]
    else:
        stages.append((str(getattr(base, "name", "model")), base, "predict"))
    for w in reversed(chain):
        suffix = str(w.name)[len(str(getattr(w.inner, "name", ""))) :] or str(w.name)
        stages.append((suffix, w, "predict"))
    return stages


def _instrument(seg: Any) -> tuple[dict[str, float], Callable[[], None]]:
    """Wrap each stage's method in a timer (instance attributes; ``restore`` removes them).
    Returns the running totals, s, per stage *including* its inner stages, and ``restore``."""
    total: dict[str, float] = {}
    patched: list[tuple[Any, str]] = []
    for name, obj, meth in stage_layers(seg):
        fn = getattr(obj, meth)
        total[name] = 0.0

        def timed(*a: Any, _fn: Callable = fn, _name: str = name, **k: Any) -> Any:
            t0 = time.perf_counter()
            try:
                return _fn(*a, **k)
            finally:
                total[_name] += time.perf_counter() - t0

        setattr(obj, meth, timed)
        patched.append((obj, meth))

    def restore() -> None:
        for obj, meth in patched:
            if meth in vars(obj):
                delattr(obj, meth)

    return total, restore


def bench_seg_speed(
    data: str | Path,
    models: list[str],
    checkpoint: str | None = None,
    n: int = 40,
    rounds: int = 3,
    warmup: int = 3,
    out: str | Path | None = None,
) -> dict[str, Any]:
    """Time each model on the first ``n`` images of ``data`` (a folder with ``images/``, or a
    folder of images), ``rounds`` rounds in turn after ``warmup`` untimed images each.

    Returns:
        ``{"models": {model: {"ms_per_image", "fps", "stages": {stage: ms per image},
        "rounds_ms": [...]}}, "n_images", "threads", "blas_threads", "hardware",
        "environment"}``; also written
        to ``out/seg_speed.json`` when ``out`` is given.

    Raises:
        SpecError: no images, an unreadable image, or an unknown model or checkpoint.
    """
    from cablesort.perception.segmenter import get_segmenter

    if n < 1 or rounds < 1:
        raise SpecError("--n/--rounds", "need at least one image and one round")
    folder = Path(data)
    folder = folder / "images" if (folder / "images").is_dir() else folder
    paths = sorted(p for p in folder.glob("*") if p.suffix.lower() in (".png", ".jpg", ".jpeg"))
    if not paths:
        raise SpecError("--data", f"no images in {folder}")
    images = [read_rgb(p) for p in paths[:n]]
    segs = {m: get_segmenter(m, checkpoint) for m in models}
    for s in segs.values():
        for im in images[:warmup]:
            s.predict(im)
    per_round: dict[str, list[dict[str, float]]] = {m: [] for m in models}
    for _ in range(rounds):
        for m, s in segs.items():
            total, restore = _instrument(s)
            t0 = time.perf_counter()
            try:
                for im in images:
                    s.predict(im)
            finally:
                restore()
            row = {"total": time.perf_counter() - t0, **total}
            per_round[m].append(row)
    result: dict[str, Any] = {"models": {}}
    for m, rows in per_round.items():
        med = sorted(rows, key=lambda r: r["total"])[len(rows) // 2]
        names = [name for name, _, _ in stage_layers(segs[m])]
        own, inner = {}, 0.0  # each stage less the stages inside it
        for name in names:
            if name == "network":
                own[name] = med[name]
                continue
            own[name] = med[name] - inner
            inner = med[name]
        if "network" in own:
            post = names[1]
            own[post] = med[post] - med["network"]
        ms = 1000.0 * med["total"] / len(images)
        result["models"][m] = {
            "ms_per_image": round(ms, 1),
            "fps": round(1000.0 / ms, 2),
            "stages": {k: round(1000.0 * v / len(images), 1) for k, v in own.items()},
            "rounds_ms": [round(1000.0 * r["total"] / len(images), 1) for r in rows],
        }
    result.update(
        data=str(data),
        checkpoint=checkpoint,
        n_images=len(images),
        image_shape=list(images[0].shape[:2]),
        rounds=rounds,
        threads=torch_threads(),
        blas_threads=blas_threads(),
        hardware=hardware(torch_threads()),
        environment=environment(),
    )
    if out is not None:
        atomic_write_json(ensure_writable_dir(out) / "seg_speed.json", result)
    return result


def blas_threads() -> list[int]:
    """The thread counts of the BLAS libraries loaded now (see :mod:`cablesort.perception.blas`)."""
    from threadpoolctl import threadpool_info

    return sorted({int(d["num_threads"]) for d in threadpool_info() if d["user_api"] == "blas"})


def pipeline_order(model: str, stages: dict[str, float]) -> list[tuple[str, float]]:
    """A model's stages in the order its image passes them: ``network`` first, then its own
    post-processing (or its one stage), then each ``+suffix`` in the order of the model's name
    (``seg_speed.json`` stores them by key)."""
    suffixes = ["+" + s for s in model.split("+")[1:]]
    first = [k for k in stages if k == "network"]
    inner = [k for k in stages if k != "network" and k not in suffixes]
    return [(k, stages[k]) for k in first + inner + [s for s in suffixes if s in stages]]


def format_seg_speed(r: dict[str, Any]) -> str:
    """A table: ms per image and FPS per model, then each stage's ms."""
    h, w = r["image_shape"]
    lines = [
        f"seg-speed: {r['n_images']} images ({w}x{h}), median of {r['rounds']} rounds, "
        f"{r['hardware']}"
        + (
            f", BLAS {'/'.join(map(str, r['blas_threads']))} thread(s)"
            if r.get("blas_threads")
            else ""
        ),
        f"{'model':<24} {'ms/img':>7} {'FPS':>6}  stages (ms/img)",
    ]
    for m, s in r["models"].items():
        stages = ", ".join(f"{k} {v:.1f}" for k, v in pipeline_order(m, s["stages"]))
        lines.append(f"{m:<24} {s['ms_per_image']:>7.1f} {s['fps']:>6.2f}  {stages}")
    return "\n".join(lines)
