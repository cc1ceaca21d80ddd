"""`hsi affordance`: stage 1's map of a scene for a sentence (configs/hsi_affordance.yaml).

    hsi affordance scene=demo:bedroom text="lie down on the bed" out=map.npz [render=map.png]

The pipeline's first arrows (`hsi.pipeline`: load the scene, ground the sentence, plan, crop
around the plan) give afford-motion's crop; the stage-1 model (`checkpoint`) predicts the map on
it. `map.npz` (read with `numpy.load(..., allow_pickle=False)`): `points` (N, 3) in the scene
frame, `map` (N, 6) in [0, 1] (pelvis, left foot, right foot, neck, left wrist, right wrist),
`crop_points` (N, 3) in the crop frame, `scene_to_crop` (4, 4), `instance` (N,), `target`
(the grounded instance id, -1 for none) and `text`. `render=` writes the picture of
`hsi.render.map_view` (top-down and three-quarter, one panel per channel, target outlined).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from msq_hsi.atomic import atomic_path, check_output, writable_dir


@dataclass
class AffordanceCommandConfig:
    scene: str = "demo:living_room"
    text: str = "sit on the sofa"
    loader: str = "auto"
    target: int | None = None
    start: list[float] | None = None
    checkpoint: str = "checkpoints/affordance"
    out: str = "outputs/affordance/map.npz"
    render: str | None = None
    seed: int = 0
    crop_size: float = 4.0
    crop_points: int = 8192
    planner: str = "astar"
    planner_options: dict = field(default_factory=dict)


def main(overrides: list[str]) -> dict:
    from hsi.pipeline import PipelineConfig, ground, load_scene, make_crop, make_plan
    from hsi.scene_condition import load_predictor
    from msq.config import compose
    from scenes.crop import apply_transform, invert

    cfg = compose("hsi_affordance", overrides, AffordanceCommandConfig)
    out = Path(cfg.out)
    if out.suffix.lower() != ".npz":
        raise ValueError(f"out={cfg.out}: expected a .npz file name")
    if cfg.render and Path(cfg.render).suffix.lower() != ".png":
        raise ValueError(f"render={cfg.render}: expected a .png file name")
    # an existing folder named map.npz is refused here, not by os.replace after the model ran
    check_output(out, "out")
    if cfg.render:
        check_output(cfg.render, "render")
    writable_dir(out.parent)
    if cfg.render:
        writable_dir(Path(cfg.render).parent)
    model = load_predictor(cfg.checkpoint, "checkpoint")
    pipe = PipelineConfig(scene=cfg.scene, text=cfg.text, loader=cfg.loader, target=cfg.target,
                          start=cfg.start, seed=cfg.seed, planner=cfg.planner,
                          planner_options=dict(cfg.planner_options), crop_size=cfg.crop_size,
                          crop_points=cfg.crop_points)
    scene = load_scene(pipe)
    said = ground(scene, cfg.text, cfg.target)
    crop = make_crop(scene, make_plan(scene, said, pipe), pipe)
    amap = model.predict(crop.points, cfg.text, seed=cfg.seed)
    points = apply_transform(invert(crop.matrix), crop.points.xyz.astype(np.float64))
    target = -1 if said.target_id is None else int(said.target_id)
    with atomic_path(out) as tmp, open(tmp, "wb") as fh:
        np.savez_compressed(fh, points=points.astype(np.float32), map=amap.astype(np.float32),
                            crop_points=crop.points.xyz, scene_to_crop=crop.matrix,
                            instance=crop.points.instance, target=np.int64(target),
                            text=np.str_(cfg.text))
    k = int(np.argmax(amap[:, 0]))
    on = crop.points.instance[k] == target if target >= 0 else None
    print(f"understood: {said.action} -> {said.target_label} (instance {said.target_id}); "
          f"{said.why}")
    print(f"map of {len(points)} points; the highest pelvis value at "
          f"{np.round(points[k], 2).tolist()}"
          + ("" if on is None else f" ({'on' if on else 'not on'} the target)"))
    if cfg.render:
        from hsi.render.map_view import render_map

        mask = crop.points.instance == target
        render_map(points, amap, cfg.render, points[mask] if target >= 0 else None,
                   title=f"{cfg.text}  ({scene.name})")
    print(f"wrote {out}" + (f" and {cfg.render}" if cfg.render else ""))
    return {"out": str(out), "argmax": points[k].tolist(), "on_target": on}
