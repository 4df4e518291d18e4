"""``cablesort demo``: the whole pipeline that exists so far, on one scene, from pixels to physics.

Settle a seeded pile → render the calibrated camera → segment with the shipped model (no ground
truth) → skeletons, crossings, over/under → grasp pair lifted to 3D → both arms grasp, lift 10 cm
and move 10 cm in the physics. Straightening by force jump and placing in the target region are
later issues; the demo reports honestly where it stops.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from cablesort.io import atomic_write_json, ensure_writable_dir, write_png

__all__ = ["run_demo"]


def run_demo(
    seed: int = 0,
    out: str | Path = "out/demo",
    pad: str = "eagle_claw",
    model: str = "fastseg",
    checkpoint: str | None = None,
    errors: str = "realistic",
) -> dict[str, Any]:
    """Run the demo; writes pictures and ``demo.json`` to ``out`` and returns the record.

    Files: ``scene.png`` (camera image), ``segmentation.png`` (model masks),
    ``plan.png`` (Fig. 3 style: masks, centerlines, crossings, grasp points, tangents),
    ``grasp.png`` / ``lift.png`` / ``move.png`` (camera after each stage), ``demo.json``.
    """
    from cablesort.geometry import label_image
    from cablesort.perception.segmenter import get_segmenter
    from cablesort.pipeline import TrialCfg, prepare_scene, run_trial
    from cablesort.viz import overlay_instances, overlay_plan

    root = ensure_writable_dir(out)
    seg = get_segmenter(model, checkpoint)  # fail before any physics if the model is missing
    prep = prepare_scene(seed, seg, errors=errors)  # settle, render, segment, structure, plan
    scene, rgb, masks, plan = prep.scene, prep.rgb, prep.masks, prep.plan
    write_png(root / "scene.png", rgb)
    lab = label_image(masks, rgb.shape[:2])
    write_png(root / "segmentation.png", overlay_instances(rgb, lab))
    write_png(root / "plan.png", overlay_plan(rgb, prep.structure, plan))
    rec: dict[str, Any] = {
        "seed": seed,
        "model": model,
        "pad": pad,
        "errors": errors,
        "n_cables": scene.n_cables,
        "n_instances": len(masks),
        "plan": plan.to_dict(),
    }
    target = prep.target  # the true cable the model's target mask shows
    rec["target_cable"] = target
    if target < 0:
        rec["failure"] = f"no_plan:{plan.reason}" if not plan.ok else "target_not_a_cable"
    else:

        def shot(stage: str, world: Any) -> None:
            write_png(root / f"{stage}.png", world.render_rgb())

        rec["trial"] = run_trial(prep, TrialCfg(pad=pad), snapshot=shot)
        rec["failure"] = rec["trial"]["failure"]
    rec["reached"] = "move" if rec.get("trial", {}).get("move") else rec["failure"] or "nothing"
    atomic_write_json(root / "demo.json", rec, indent=1)
    return rec
