"""``cablesort demo``: one sorting episode of one scene, from pixels to physics.

Settle a seeded pile; then, step after step (:func:`cablesort.episode.run_episode`): render the
calibrated camera with the arms out of view → segment with the shipped model (no ground truth) →
skeletons, crossings, over/under → a grasp pair lifted to 3D → both arms grasp and lift 10 cm →
stretch until the bilateral force jump → carry to the next lane of the target region, lower,
release in three phases → observe again, until the pile is sorted, nothing graspable is left, or
the step budget is spent. The demo reports honestly where it stops.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from cablesort.io import atomic_write_json, ensure_writable_dir, write_png

__all__ = ["run_demo", "DEMO_SEED"]

DEMO_SEED = 2
"""The default scene: five cables, four lifted, straightened and laid in the target region in
one episode, two of them counted as sorted (README: what happens on it and on scenes 3-12)."""

_STAGE_CAPTION = {
    "observe": "observed, planned: grasping",
    "end": "episode over",
    "grasp": "lifting",
    "lift": "stretching until the force jump",
    "stretched": "carrying, lowering, releasing",
    "placed": "back home",
}


def run_demo(
    seed: int = DEMO_SEED,
    out: str | Path = "out/demo",
    pad: str = "eagle_claw",
    model: str = "fastseg",
    checkpoint: str | None = None,
    errors: str = "realistic",
    max_steps: int = 8,
    video: bool = True,
    fps: float = 2.0,
    speed: float = 4.0,
    progress: Any = None,
) -> dict[str, Any]:
    """Run the demo; writes pictures, the video and ``episode.json`` to ``out``.

    Files: ``scene.png`` (the first camera image), per step ``k``: ``step{k}_plan.png``
    (Fig. 3 style: masks, centerlines, crossings, grasp points), ``step{k}_done.png`` (an
    overview of pile, arms and target region after the step), ``step{k}_force.png`` (Fig. 4
    style, when the cable was lifted and stretched); ``episode.mp4`` (scene camera | overview,
    the step written on each frame, ``fps`` frames per simulated second played ``speed`` times
    faster than real time); ``episode.json``
    (:func:`~cablesort.episode.run_episode`'s record).

    Args:
        seed: Scene seed.
        out: Output folder.
        pad: Fingertip pad.
        model: Registered segmenter.
        checkpoint: Its checkpoint (default: shipped).
        errors: Error preset.
        max_steps: Picks at most.
        video: Write ``episode.mp4``.
        fps: Video frames per simulated second.
        speed: Playback speed-up of the video.
        progress: Called with a line after each step (e.g. ``print``).

    Raises:
        SpecError: an unknown model, pad or error preset, or a missing checkpoint (before any
            physics).
    """
    import dataclasses

    from cablesort.episode import EpisodeCfg, run_episode
    from cablesort.error_model import error_preset
    from cablesort.perception.segmenter import get_segmenter
    from cablesort.plots import plot_force_trace
    from cablesort.sim.gripper import GripperCfg
    from cablesort.straightening import StraightenCfg
    from cablesort.video import VideoRecorder
    from cablesort.viz import overlay_plan

    root = ensure_writable_dir(out)
    seg = get_segmenter(model, checkpoint)  # fail before any physics if the model is missing
    error_preset(errors)
    GripperCfg(pad=pad).validate()
    cfg = EpisodeCfg(errors=errors, max_steps=max_steps, straighten=StraightenCfg(pad=pad))
    rec_video = VideoRecorder(root / "episode.mp4", fps, speed) if video else None

    def on_plan(k: int, rgb: Any, structure: Any, plan: Any) -> None:
        if k == 0:
            write_png(root / "scene.png", rgb)
        write_png(root / f"step{k}_plan.png", overlay_plan(rgb, structure, plan))

    def shot(stage: str, world: Any) -> None:
        k, _, name = stage.partition(":")
        name = name.split(":")[-1]
        if rec_video is not None:
            rec_video.caption = f"step {k}: {_STAGE_CAPTION.get(name, name)}"
            rec_video.grab(world)
        if name == "placed":
            write_png(root / f"step{k}_done.png", world.render_view())

    try:
        rec = run_episode(
            seed,
            seg,
            cfg,
            snapshot=shot,
            progress=progress,
            on_plan=on_plan,
            on_tick=rec_video,
        )
    finally:
        path = None if rec_video is None else rec_video.close()
    rec["model"] = model
    for row, trace in zip(rec["steps"], rec["traces"], strict=True):
        if trace:
            plot_force_trace(
                {**row, "seed": seed, "rule": cfg.rule, "trace": trace},
                root / f"step{row['step']}_force.png",
            )
    if rec_video is not None:
        rec["video"] = None if path is None else path.name
        rec["video_frames"] = rec_video.n_frames
        rec["video_speed"] = speed
    rec["settings"] = dataclasses.asdict(cfg)
    atomic_write_json(root / "episode.json", rec, indent=1)
    return rec
