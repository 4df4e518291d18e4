"""``cablesort demo``: the whole pipeline that exists so far, on one scene, from pixels to physics.

Settle a seeded pile → render the calibrated camera → segment with the shipped model (no ground
truth) → skeletons, crossings, over/under → grasp pair lifted to 3D → both arms grasp and lift
10 cm → stretch until the bilateral force jump → carry to the first lane of the target region,
lower, release in three phases (:func:`cablesort.straightening.run_straighten`). One cable, one
pass: the perceive-act loop over the whole pile is a later issue; the demo reports honestly
where it stops.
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

    Files: ``scene.png`` (camera image), ``segmentation.png`` (model masks), ``plan.png``
    (Fig. 3 style: masks, centerlines, crossings, grasp points, tangents), ``grasp.png`` /
    ``lift.png`` / ``stretch.png`` / ``place.png`` (an overview of pile, arms and target region
    after each stage), ``force_trace.png`` (Fig. 4 style) and ``demo.json``.
    """
    from cablesort.geometry import label_image
    from cablesort.perception.segmenter import get_segmenter
    from cablesort.pipeline import prepare_scene
    from cablesort.straightening import StraightenCfg, run_straighten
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
        names = {"force_jump:stretched": "stretch", "force_jump:placed": "place"}

        def shot(stage: str, world: Any) -> None:
            write_png(root / f"{names.get(stage, stage)}.png", world.render_view())

        (row,) = run_straighten(prep, ("force_jump",), StraightenCfg(pad=pad), snapshot=shot)
        if row.get("trace"):
            from cablesort.plots import plot_force_trace

            plot_force_trace(row, root / "force_trace.png")
        rec["trial"] = row
        rec["failure"] = row["failure"]
    t = rec.get("trial", {})
    stages = [k for k in ("grasp", "lifted", "straightened", "placed") if t.get(k)]
    rec["reached"] = stages[-1] if stages else rec["failure"] or "nothing"
    atomic_write_json(root / "demo.json", rec, indent=1)
    return rec
