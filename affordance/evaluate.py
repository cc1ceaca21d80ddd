"""Stage-1 figures on held-out crops: map error against the ground truth and two baselines, and
whether the map points at the right object.

    python -m affordance.evaluate checkpoint=DIR data=CROPS [blind=DIR] [out=STEM] [limit=N]

- map error: MSE of the normalised map (the training target), per channel (JOINTS order) and
  overall, for the model, the training-set mean map (each channel's mean value everywhere: its
  error is the channel's variance on these crops) and a text-blind model (`blind=`: one trained
  with `model.text_drop=1.0`; without it, the model itself with the text replaced by its learned
  null sentence, reported as "model, text withheld").
- target hit: the crop point with the highest pelvis value. Sit, lie and stand up: it must lie
  on the target instance (a stand-up starts seated on it); walk to: within 0.5 m of the target's
  nearest point. Rates per action and overall, and the mean distance from that point to the
  target (0 on it). The same rule on the ground-truth map is its ceiling: a walk's pelvis
  passes every point of its path at the same height, so the argmax lies anywhere along the path,
  and the ground truth itself often misses the 0.5 m of a walk-to.
Writes `STEM.md` (tables) and `STEM.json` (every figure, the command) atomically.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from affordance.data import Crop, CropSet
from affordance.maps import JOINT_NAMES
from affordance.predictor import AffordancePredictor
from msq_hsi.atomic import write_atomic

WALK_RADIUS = 0.5
ON_TARGET = ("sit", "lie", "stand up")


@dataclass
class EvalConfig:
    checkpoint: str = "checkpoints/affordance"
    data: str = "outputs/affordance/crops/test"
    blind: str | None = None
    out: str = "outputs/affordance/eval"
    limit: int | None = None
    batch_size: int = 8
    threads: int = 0


def target_hit(crop: Crop, amap: np.ndarray) -> tuple[bool, float]:
    """(hit, distance m of the pelvis argmax point to the target's nearest point)."""
    k = int(np.argmax(amap[:, 0]))
    target = crop.instance == crop.target
    if not target.any():
        return False, float("nan")
    d = float(np.linalg.norm(crop.xyz[target] - crop.xyz[k], axis=1).min())
    if crop.action in ON_TARGET:
        return bool(crop.instance[k] == crop.target), d
    return d <= WALK_RADIUS, d


def _predict(model: AffordancePredictor, crops: list[Crop], text: bool) -> np.ndarray:
    return model.predict_batch([c.xyz for c in crops], [c.rgb for c in crops],
                               [c.texts[0] for c in crops], [c.label for c in crops],
                               geometry=[c.geometry for c in crops], text=text)


def evaluate(cfg: EvalConfig) -> dict[str, Any]:
    import torch

    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    model = AffordancePredictor.from_pretrained(cfg.checkpoint)
    blind = AffordancePredictor.from_pretrained(cfg.blind) if cfg.blind else None
    crops = CropSet(cfg.data, cfg.limit)
    stats = model.stats
    rows: dict[str, list] = {"model": [], "blind": [], "mean": []}
    hits: dict[str, list] = {"model": [], "blind": [], "truth": []}
    actions: list[str] = []
    t0 = time.perf_counter()
    for start in range(0, len(crops), cfg.batch_size):
        batch = [crops.crop(i) for i in range(start, min(len(crops), start + cfg.batch_size))]
        ours = _predict(model, batch, text=True)
        other = _predict(blind, batch, text=True) if blind else _predict(model, batch, False)
        for c, a, b in zip(batch, ours, other, strict=True):
            gt = stats.normalise(c.map)
            rows["model"].append(((stats.normalise(a) - gt) ** 2).mean(0))
            rows["blind"].append(((stats.normalise(b) - gt) ** 2).mean(0))
            rows["mean"].append(((np.zeros_like(gt) - gt) ** 2).mean(0))
            hits["model"].append(target_hit(c, a))
            hits["blind"].append(target_hit(c, b))
            hits["truth"].append(target_hit(c, c.map))
            actions.append(c.action)
    wall = time.perf_counter() - t0
    names = {"model": "model", "blind": "text-blind model" if blind else
             "model, text withheld", "mean": "training-set mean map",
             "truth": "ground-truth map (the rule's ceiling)"}
    mse = {names[k]: {"overall": float(np.mean(v)), **{n: float(np.mean(np.stack(v)[:, j]))
                                                      for j, n in enumerate(JOINT_NAMES)}}
           for k, v in rows.items()}
    acts = sorted(set(actions))
    hit = {}
    for k, v in hits.items():
        arr = np.array([h for h, _ in v], bool)
        dist = np.array([d for _, d in v], float)
        per = {a: {"rate": float(arr[np.array(actions) == a].mean()),
                   "distance_m": float(np.nanmean(dist[np.array(actions) == a])),
                   "n": int((np.array(actions) == a).sum())} for a in acts}
        hit[names[k]] = {"overall": float(arr.mean()), "distance_m": float(np.nanmean(dist)),
                         **per}
    result = {"checkpoint": cfg.checkpoint, "data": cfg.data, "crops": len(crops),
              "mse": mse, "target_hit": hit, "wall_s": round(wall, 1),
              "command": "python -m affordance.evaluate " + " ".join(sys.argv[1:])}
    out = Path(cfg.out)
    write_atomic(out.with_suffix(".json"), json.dumps(result, indent=2) + "\n")
    write_atomic(out.with_suffix(".md"), markdown(result))
    return result


def markdown(r: dict[str, Any]) -> str:
    lines = [f"Held-out crops: {r['crops']} ({r['data']}); checkpoint {r['checkpoint']}.", "",
             "| map error (MSE, normalised) | overall | " + " | ".join(JOINT_NAMES) + " |",
             "|---|" + "---|" * (len(JOINT_NAMES) + 1)]
    for name, m in r["mse"].items():
        lines.append(f"| {name} | {m['overall']:.4f} | "
                     + " | ".join(f"{m[n]:.4f}" for n in JOINT_NAMES) + " |")
    acts = [a for a in next(iter(r["target_hit"].values())) if a not in ("overall",
                                                                         "distance_m")]
    lines += ["", "| target hit (pelvis argmax) | overall | " + " | ".join(acts)
              + " | distance to target (m) |", "|---|" + "---|" * (len(acts) + 2)]
    for name, h in r["target_hit"].items():
        lines.append(f"| {name} | {h['overall']:.3f} | "
                     + " | ".join(f"{h[a]['rate']:.3f} (n={h[a]['n']})" for a in acts)
                     + f" | {h['distance_m']:.3f} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> dict[str, Any]:
    from msq.config import compose

    cfg = compose("eval/affordance", list(sys.argv[1:] if argv is None else argv), EvalConfig)
    check_config(cfg)
    result = evaluate(cfg)
    print(markdown(result))
    return result


def check_config(cfg: EvalConfig) -> None:
    """The settings, the crop folder and the output checked before a model is loaded."""
    from affordance.train import check_crops
    from msq_hsi.atomic import check_output

    if cfg.batch_size < 1:
        raise ValueError(f"batch_size={cfg.batch_size}: expected at least 1 crop")
    if cfg.threads < 0:
        raise ValueError(f"threads={cfg.threads}: expected >= 0 (0 = torch's default)")
    check_crops("data", cfg.data, cfg.limit)
    out = Path(cfg.out)
    check_output(out.with_suffix(".json"), "out")
    check_output(out.with_suffix(".md"), "out")


if __name__ == "__main__":
    from msq.verbs import Keys, main_module

    sys.exit(main_module("python -m affordance.evaluate", main,
                         keys=Keys(EvalConfig, "eval/affordance"),
                         about="Score a stage-1 model on cached test crops."))
