"""What `hsi generate` writes and prints for a pipeline `Result`.

Files in `out/` (all atomic): per motion `motion.{npz,bvh,glb}` (several motions:
`motion_<k>.*`) through the exporter plugins (`exporters`, default npz, bvh, glb), `scores.json`
(every chosen motion's figures, and every candidate's when a hook drew more), `summary.json`
(the whole record: request, grounding, plan, hooks, scores, timings) and `summary.md` (the same
as a table); with `render`, `motion.mp4` and `motion_sheet.png` of the first motion in its
scene (`hsi.render.renderer`).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from msq_hsi.atomic import writable_dir, write_atomic

if TYPE_CHECKING:
    from hsi.plugin_types import Candidate, Grounding, Plan, SceneCrop
    from msq.motion import Motion


class Result(Protocol):
    """What this module reads of a `hsi.pipeline.Result` (that module imports this one, so the
    shape is restated here instead of imported)."""

    config: Any
    scene: Any
    grounding: Grounding
    plan: Plan
    crop: SceneCrop
    motions: list[Motion]
    scores: list[dict[str, float]]
    candidates: list[Candidate]
    hooks: dict[str, dict[str, Any]]
    timings: dict[str, float]

EXPORTERS = ("npz", "bvh", "glb")


def _clean(value: Any) -> Any:
    if isinstance(value, float):
        return None if math.isnan(value) or math.isinf(value) else round(value, 6)
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    if hasattr(value, "tolist"):
        return _clean(value.tolist())
    return value


def summary(result: Result) -> dict[str, Any]:
    """The JSON record of a request (module docstring)."""
    cfg = result.config
    return _clean({
        "request": asdict(cfg), "scene": result.scene.name,
        "understood": result.grounding.to_dict(), "plan": result.plan.to_dict(),
        "crop": {"size_m": result.crop.size, "points": len(result.crop.points),
                 "scene_to_crop": result.crop.matrix},
        "generator": cfg.generator, "planner": cfg.planner, "hooks": result.hooks,
        "motions": [{"frames": m.num_frames, "fps": m.fps, "duration_s": m.duration,
                     "scores": s} for m, s in zip(result.motions, result.scores, strict=True)],
        "candidates": [{"index": c.index, "scores": c.scores} for c in result.candidates],
        "condition": condition_summary(result),
        "timings_s": result.timings, "total_s": sum(result.timings.values()),
    })


def condition_summary(result: Result) -> dict[str, Any] | None:
    """Where stage 1's map points (None without a scene condition): the crop point with the
    highest pelvis value in the scene frame, and whether it lies on the grounded target."""
    cond = getattr(result, "condition", None)
    if cond is None:
        return None
    import numpy as np

    from scenes.crop import apply_transform, invert

    k = int(np.argmax(cond.map[:, 0]))
    point = apply_transform(invert(cond.matrix), cond.points.xyz[k:k + 1].astype(np.float64))[0]
    target = result.grounding.target_id
    return {"source": cond.source, "pelvis_argmax": np.round(point, 3).tolist(),
            "on_target": None if target is None else bool(cond.points.instance[k] == target)}


def _fmt(scores: dict[str, float]) -> str:
    def f(key: str, unit: str = "", digits: int = 3) -> str:
        v = scores.get(key)
        return "n/a" if v is None or (isinstance(v, float) and math.isnan(v)) else \
            f"{v:.{digits}f}{unit}"

    return (f"goal distance {f('goal_distance', ' m')}, contact {f('contact')}, "
            f"non-collision {f('non_collision', '', 4)}, foot skating "
            f"{f('foot_skating', ' m/s')}, floor penetration max "
            f"{f('floor_penetration_max', ' m')}")


def markdown(record: dict[str, Any]) -> str:
    """summary.md: the record as a two-column table."""
    u, p = record["understood"], record["plan"]
    target = (f"{u['target_label']} (instance {u['target_id']})" if u["target_id"] is not None
              else "none (free text)")
    rows = [("instruction", u["text"]), ("scene", record["scene"]),
            ("action", u["action"]), ("target", target), ("why", u["why"]),
            ("model sentence", u["motion_text"]),
            ("plan", f"{record['planner']}: start {p['start_xy']} facing "
                     f"{p['start_yaw_deg']} deg, approach {p['goal_xy']}, path {p['path_m']} m, "
                     f"{p['frames']} frames @ {p['fps']:g} fps ({p['duration_s']:.2f} s); "
                     + ", ".join(f"{n} {a}-{b}" for n, a, b in p["phases"])),
            ("generator", record["generator"])]
    for name, rep in record["hooks"].items():
        rows.append((f"hook {name}", json.dumps(rep)[:400]))
    for k, m in enumerate(record["motions"]):
        rows.append((f"motion {k}", f"{m['frames']} frames @ {m['fps']:g} fps; "
                                    + _fmt({kk: (math.nan if v is None else v)
                                            for kk, v in m["scores"].items()})))
    rows.append(("time per stage", ", ".join(f"{k} {v:.2f} s" for k, v in
                                             record["timings_s"].items())
                 + f"; total {record['total_s']:.2f} s"))
    if record.get("files"):
        rows.append(("files", ", ".join(record["files"])))
    lines = ["| quantity | value |", "|---|---|"]
    lines += [f"| {k} | {str(v).replace('|', '/')} |" for k, v in rows]
    return "\n".join(lines) + "\n"


def understood(result: Result) -> str:
    """The printed lines: what was understood from the sentence, the plan, the scores."""
    g, p = result.grounding, result.plan
    target = f"{g.target_label} (instance {g.target_id})" if g.target_id is not None else \
        "nothing in the scene (free text)"
    lines = [f"understood: {g.action} -> {target}; {g.why}",
             f"model sentence: \"{g.motion_text}\"",
             f"plan: {p.frames} frames @ {p.fps:g} fps, path "
             f"{p.to_dict()['path_m']} m from {p.to_dict()['start_xy']}"]
    for k, s in enumerate(result.scores):
        lines.append(f"motion {k}: {_fmt(s)}")
    for name, rep in result.hooks.items():
        if name == "rerank" and rep:
            lines.append(f"rerank: kept {rep['chosen']} of {rep['candidates']} (cost "
                         f"{rep['chosen_cost']} vs {rep['first_cost']} for the first, mean "
                         f"{rep['mean_cost']})")
        elif rep:
            lines.append(f"{name}: {json.dumps(rep)[:200]}")
    lines.append("time: " + ", ".join(f"{k} {v:.2f} s" for k, v in result.timings.items()))
    return "\n".join(lines)


def _names(k: int, count: int) -> str:
    return "motion" if count == 1 else f"motion_{k}"


def save(result: Result, out: Path, render: bool = False,
         exporters: Sequence[str] = EXPORTERS) -> dict[str, Any]:
    """Write the files of the module docstring into `out`; returns the summary record."""
    from hsi.export import export

    out = Path(out)
    writable_dir(out)
    t0 = time.perf_counter()
    files: list[str] = []
    count = len(result.motions)
    for k, motion in enumerate(result.motions):
        written = export(motion, result.scene, out, formats=list(exporters),
                         scores=None, name=_names(k, count), scene_id=result.scene.name)
        files += [p.name for p in written.values()]
    scores = {"motions": result.scores,
              "candidates": [c.scores for c in result.candidates]
              if len(result.candidates) > count else None}
    write_atomic(out / "scores.json", json.dumps(_clean(scores), indent=2) + "\n")
    files.append("scores.json")
    if render:
        from hsi.render.config import render_config
        from hsi.render.renderer import render_motion

        video = render_motion(result.motions[0], result.scene, out=out / "motion.mp4",
                              config=render_config([]), sheet=out / "motion_sheet.png",
                              target=result.grounding.target_id, text=result.config.text,
                              progress=False)
        files += [video.name, "motion_sheet.png"]
    result.timings["export"] = time.perf_counter() - t0
    record = summary(result)
    record["files"] = sorted(files + ["summary.json", "summary.md"])
    write_atomic(out / "summary.json", json.dumps(record, indent=2) + "\n")
    write_atomic(out / "summary.md", markdown(record))
    return record
