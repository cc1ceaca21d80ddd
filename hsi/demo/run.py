"""`hsi demo`: the project's main job on its default input (see configs/demo.yaml).

1. scene: `hsi generate`'s pipeline (`hsi.pipeline`) on the demo room and a HUMANISE-style
   instruction: the sentence grounded to an instance, the planner's path, the "control"
   generator, scores in the room, a video and contact sheet, NPZ / BVH / GLB exports;
2. data engine: the same request as the data engine makes it (the synthetic body walks to the
   grounded seat and sits down), checked for quality and scored the same way, the reference the
   generated motion is compared to;
3. mocap: a real CMU take imported, both representations and back, BVH round trip (skipped with
   a note when ../shared/data is absent);
4. motion tasks of the generator bundle (hsi/demo/tasks.py; skipped with a note without one).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hsi.demo.tasks import TasksDemoConfig, markdown_rows, run_tasks_demo
from msq.config import compose
from msq.io import load_bvh, read_motion, save_bvh
from msq.plot import plot_keyframes
from msq.representation import get_representation
from msq.skeleton import bone_lengths, standing_height
from msq_hsi.atomic import write_atomic
from msq_hsi.paths import data_root


@dataclass
class DemoConfig:
    room: str = "demo:living_room"
    instruction: str = "sit on the sofa"
    loader: str = "auto"
    start: list[float] = field(default_factory=lambda: [2.2, -1.4])
    seed: int = 0
    generator: str = "control"
    scene_checkpoint: str = "checkpoints/msq-hsi"   # generator=scene's bundle (stage 2)
    follow: str = "none"
    guide: str = "all"
    also: list[str] = field(default_factory=lambda: ["scene"])  # generators run beside it
    hooks: list[str] = field(default_factory=list)
    affordance: str = "model"
    affordance_checkpoint: str = "checkpoints/affordance"
    width: int = 640
    height: int = 480
    camera: str = "threequarter"
    take: str | None = None
    data_root: str | None = None   # the real-data folder; None = $MSQ_HSI_DATA or ../shared/data
    asf: str | None = None
    fps: float | None = None
    out: str = "outputs/demo"
    plot_frames: int = 6
    tasks_checkpoint: str | None = "checkpoints/msq-t2m"
    tasks: TasksDemoConfig = field(default_factory=TasksDemoConfig)


def _default_take(root: str | None = None) -> Path:
    path = data_root(root) / "cmu" / "131_01.bvh"
    if not path.is_file():
        raise FileNotFoundError(
            f"the default take {path} is absent (it ships in ../shared/data beside the project; "
            "data_root= or $MSQ_HSI_DATA point elsewhere); pass take=PATH to any BVH file, or "
            "take=FILE.amc asf=FILE.asf"
        )
    return path


def _per_joint_error_mm(a: np.ndarray, b: np.ndarray) -> dict[str, float]:
    err = np.linalg.norm(np.asarray(a, np.float64) - np.asarray(b, np.float64), axis=-1) * 1000
    return {"mean_mm": float(err.mean()), "max_mm": float(err.max())}


def run_scene_demo(cfg: DemoConfig, out: Path) -> tuple[dict, Any]:
    """Stage 1: the pipeline on `cfg.room` and `cfg.instruction`, rendered and exported."""
    from hsi.export import export
    from hsi.pipeline import run
    from hsi.render.config import render_config
    from hsi.render.renderer import render_motion
    from msq_hsi.atomic import writable_dir

    result = run(_pipeline_config(cfg))
    writable_dir(out)  # the scene stage has its motion: the output folder can be made now
    motion, figures = result.motions[0], result.scores[0]
    render = render_config([f"width={cfg.width}", f"height={cfg.height}"])
    video = render_motion(motion, result.scene, camera=cfg.camera, out=out / "scene.mp4",
                          config=render, sheet=out / "scene_sheet.png",
                          target=result.grounding.target_id, text=motion.text, progress=False)
    files = export(motion, result.scene, out, scores=figures, name="scene_motion")
    names = [video.name, "scene_sheet.png", *(p.name for p in files.values())]
    stage1 = _affordance_picture(result, out / "affordance.png")
    if stage1 is not None:
        names.append("affordance.png")
    g, plan = result.grounding, result.plan.to_dict()
    summary = {
        "room": cfg.room, "instruction": cfg.instruction, "understood": g.to_dict(),
        "target": {"id": g.target_id, "label": g.target_label},
        "plan": {k: plan[k] for k in ("start_xy", "goal_xy", "path_m", "frames", "fps",
                                      "phases")},
        "text": motion.text, "frames": motion.num_frames, "fps": motion.fps,
        "generator": cfg.generator, "hooks": result.hooks,
        "scores": {k: float(v) for k, v in figures.items()},
        "timings_s": {k: round(v, 3) for k, v in result.timings.items()},
        "affordance": stage1,
        "files": sorted(names),
    }
    summary["also"] = {name: _also(cfg, name, result, out) for name in cfg.also
                       if name != cfg.generator}
    summary["files"] = sorted(summary["files"] + [f for a in summary["also"].values()
                                                  for f in a.get("files", [])])
    return summary, result


def _also(cfg: DemoConfig, generator: str, first: Any, out: Path) -> dict:
    """The same request through another generator (stage 2 beside `control`), scored and
    exported as `scene_motion_<generator>.*`; a missing bundle is a one-line skip."""
    from hsi.export import export
    from hsi.generators import GeneratorError
    from hsi.pipeline import run

    try:
        result = run(_pipeline_config(cfg, generator), scene=first.scene)
    except (GeneratorError, FileNotFoundError) as err:
        return {"skipped": str(err)}
    motion, figures = result.motions[0], result.scores[0]
    files = export(motion, result.scene, out, scores=figures, name=f"scene_motion_{generator}")
    return {"frames": motion.num_frames, "scores": {k: float(v) for k, v in figures.items()},
            "generate_s": round(result.timings.get("generate", 0.0), 3),
            "files": sorted(p.name for p in files.values())}


def _affordance_picture(result: Any, path: Path) -> dict | None:
    """Stage 1's map of the request drawn to `path` (the scene's crop points coloured by each
    channel, the target outlined) and where it points; None without a scene condition."""
    from hsi.generate_report import condition_summary
    from hsi.render.map_view import render_map
    from scenes.crop import apply_transform, invert

    cond = result.condition
    if cond is None:
        return None
    points = apply_transform(invert(cond.matrix), cond.points.xyz.astype(np.float64))
    target = result.grounding.target_id
    outline = points[cond.points.instance == target] if target is not None else None
    render_map(points, cond.map, path, outline,
               title=f"{result.grounding.text}  ({result.scene.name})")
    return condition_summary(result)


def run_engine_demo(cfg: DemoConfig, result: Any, out: Path) -> dict:
    """Stage 2: the data engine's own motion for the grounded sit (walk there, sit down),
    quality-checked and scored like the generated one."""
    from hsi.scoring.scorer import score
    from hsi.synth.language import instruction
    from hsi.synth.parametric_body import BodyShape
    from hsi.synth.quality import check_motion
    from hsi.synth.sequence import walk_and_sit

    room, g = result.scene, result.grounding
    if g.action != "sit":
        return {"skipped": f"the data-engine reference is a walk-and-sit; the instruction asks "
                           f"for {g.action!r}"}
    rng = np.random.default_rng(cfg.seed)
    shape = BodyShape.sample(rng)
    motion = walk_and_sit(room, g.target_id, shape, rng, start_xy=tuple(cfg.start))
    said = instruction(room, "sit", g.target_id, rng)
    if said is not None:
        motion = motion.copy(text=said.text)
    quality = check_motion(motion.joints, motion.fps, foot_heights=motion.meta["foot_heights"])
    points = room.points(8192, seed=cfg.seed)
    figures = score(motion, points, points.instance == g.target_id, action="sit", scene=room)
    motion.save(out / "engine_motion.npz")
    return {"text": motion.text, "frames": motion.num_frames, "fps": motion.fps,
            "body_stature_m": round(float(shape.stature), 3),
            "quality_passed": bool(quality.passed), "quality_failures": list(quality.failures),
            "scores": {k: float(v) for k, v in figures.items()},
            "files": ["engine_motion.npz"]}


def run_demo(cfg: DemoConfig) -> dict:
    out = Path(cfg.out)
    take: Path | None = None
    if cfg.take:  # a take the user names must exist: say so before minutes of work
        take = Path(cfg.take)
        if not take.is_file():
            raise FileNotFoundError(f"take={take}: no such motion file")
    elif cfg.data_root and not Path(cfg.data_root).expanduser().is_dir():
        # a folder the user names must exist; only the default one may be absent (skipped)
        raise FileNotFoundError(f"data_root={cfg.data_root}: no such folder (the real-data "
                                "folder, holding cmu/131_01.bvh; null = $MSQ_HSI_DATA or "
                                "../shared/data)")
    else:
        try:
            take = _default_take(cfg.data_root)
        except FileNotFoundError as err:
            skipped = str(err)
    check_demo(cfg)
    if take is not None:  # an unreadable take: said now, not after the first stages wrote
        read_motion(take, asf=cfg.asf, fps=cfg.fps)
    scene, result = run_scene_demo(cfg, out)
    summary = {"scene": scene, "engine": run_engine_demo(cfg, result, out)}
    summary["mocap"] = run_mocap_demo(cfg, take, out) if take else {"skipped": skipped}
    summary["tasks"] = run_motion_tasks(cfg, out)
    _write_summary(out, summary)
    return summary


def _pipeline_config(cfg: DemoConfig, generator: str | None = None) -> Any:
    from hsi.pipeline import PipelineConfig

    generator = generator or cfg.generator
    return PipelineConfig(scene=cfg.room, text=cfg.instruction, loader=cfg.loader,
                          start=list(cfg.start), seed=cfg.seed, generator=generator,
                          hooks=list(cfg.hooks), affordance=cfg.affordance,
                          affordance_checkpoint=cfg.affordance_checkpoint,
                          checkpoint=(cfg.scene_checkpoint if generator == "scene" else
                                      cfg.tasks_checkpoint or "checkpoints/msq-t2m"),
                          follow=cfg.follow, guide=cfg.guide)


def check_demo(cfg: DemoConfig) -> None:
    """Every setting that can be checked in a second, before the stages run: the pipeline's
    settings and plugin names, the render settings, the output folder (created only once the
    scene stage has its motion, so a bad room or sentence leaves nothing behind)."""
    from hsi.plugins import get
    from hsi.render.cameras import KINDS
    from hsi.render.config import render_config
    from hsi.scene_condition import check_source
    from msq_hsi.atomic import check_folder

    _pipeline_config(cfg)
    if cfg.generator == "control" and cfg.tasks_checkpoint:
        _check_bundle(cfg.tasks_checkpoint, "tasks_checkpoint")
    if cfg.generator == "scene":
        _check_bundle(cfg.scene_checkpoint, "scene_checkpoint")
    check_source(cfg.affordance, cfg.affordance_checkpoint, None)
    for kind, names in (("generator", [cfg.generator, *cfg.also]), ("sampler_hook", cfg.hooks),
                        ("scene_loader", [cfg.loader])):
        for name in names:
            get(kind, name)
    if cfg.camera not in KINDS or cfg.camera == "pose":
        raise ValueError(f"camera={cfg.camera!r}: expected one of "
                         f"{[k for k in KINDS if k != 'pose']}")
    render_config([f"width={cfg.width}", f"height={cfg.height}"])
    if cfg.plot_frames < 1:
        raise ValueError(f"plot_frames={cfg.plot_frames}: expected at least 1")
    if cfg.fps is not None and not cfg.fps > 0:
        raise ValueError(f"fps={cfg.fps}: expected the take's positive frame rate (or null)")
    check_folder(cfg.out)


def _check_bundle(path: str, key: str) -> None:
    """The generator bundle at `path`, named in an error by the demo's own `key` (the
    generator's message says checkpoint=)."""
    from hsi.generators import GeneratorError, bundle_folder

    try:
        bundle_folder({"checkpoint": path})
    except GeneratorError as err:
        raise GeneratorError(str(err).replace("checkpoint=", f"{key}=", 1)) from None


def run_motion_tasks(cfg: DemoConfig, out: Path) -> dict:
    """The motion-tasks stage (hsi/demo/tasks.py), inpainting the data engine's motion."""
    source = out / "engine_motion.npz"
    if not source.is_file():
        return {"skipped": "no data-engine motion to inpaint (stage 2 was skipped)"}
    return run_tasks_demo(cfg.tasks_checkpoint, cfg.tasks, scene_npz=source, out=out)


def _write_summary(out: Path, summary: dict) -> None:
    write_atomic(out / "summary.json", json.dumps(summary, indent=2))
    write_atomic(out / "summary.md", _markdown(summary))
    print(_markdown(summary))
    print(f"wrote {out}/: {', '.join(sorted(p.name for p in out.iterdir()))}")


def run_mocap_demo(cfg: DemoConfig, take: Path, out: Path) -> dict:
    """Import a real take, both representations and back, BVH export and re-import."""
    motion = read_motion(take, asf=cfg.asf, fps=cfg.fps)
    summary: dict = {
        "take": str(take),
        "frames": motion.num_frames,
        "fps": motion.fps,
        "duration_s": round(motion.duration, 3),
        "standing_height_m": round(standing_height(motion.joints), 4),
        "bone_length_std_mm_max": float(bone_lengths(motion.joints)[:, 1:].std(0).max() * 1000),
        "meta": motion.meta,
    }
    motion.save(out / "motion.npz")

    # HumanML3D features at 20 fps, and back
    m20 = motion.resample(20.0)
    h3d = get_representation("h3d263", fps=20.0)
    feats = h3d.encode(m20.joints)
    canon = h3d.canonicalize(m20.joints)
    decoded = h3d.decode(feats)
    np.save(out / "h3d263.npy", feats)
    summary["h3d263"] = {"frames": int(len(feats)), "dim": int(feats.shape[1]),
                         **_per_joint_error_mm(decoded, canon)}

    # global positions at the HSI rate (30 fps), and back
    m30 = motion.resample(30.0)
    j66 = get_representation("joints66")
    summary["joints66"] = {"frames": m30.num_frames,
                           **_per_joint_error_mm(j66.decode(j66.encode(m30.joints)), m30.joints)}

    # BVH export and re-import
    bvh_path = save_bvh(m30, out / "motion.bvh")
    again = load_bvh(bvh_path)
    n = min(len(again), len(m30))
    summary["bvh_roundtrip"] = _per_joint_error_mm(again.joints[:n], m30.joints[:n])

    plot_keyframes(
        [canon, decoded], out / "skeleton.png", labels=["canonical joints", "decoded h3d263"],
        num_frames=cfg.plot_frames, fps=20.0, title=f"{take.name}: h3d263 round trip",
    )
    return summary


def _scores(f: dict) -> str:
    return (f"goal distance {f['goal_distance']:.3f} m, contact {f['contact']:.3f}, "
            f"non-collision {f['non_collision']:.4f}, foot skating {f['foot_skating']:.3f} m/s, "
            f"floor penetration max {f['floor_penetration_max']:.3f} m")


def _markdown(summary: dict) -> str:
    sc = summary["scene"]
    u, p = sc["understood"], sc["plan"]
    rows = [
        ("scene", f"{sc['room']}: \"{sc['instruction']}\""),
        ("understood", f"{u['action']} -> {sc['target']['label']} (instance "
                       f"{sc['target']['id']}); {u['why']}"),
        ("plan", f"{p['start_xy']} -> {p['goal_xy']}, {p['path_m']} m, {p['frames']} frames @ "
                 f"{p['fps']:g} fps: " + ", ".join(f"{n} {a}-{b}" for n, a, b in p["phases"])),
        ("generated motion", f"{sc['generator']}: {sc['frames']} frames @ {sc['fps']:g} fps"),
        ("scores (generated)", _scores(sc["scores"])),
        *((f"scores ({name})", f"skipped: {a['skipped']}" if "skipped" in a else
           _scores(a["scores"]) + f" ({a['frames']} frames; scene_motion_{name}.*)")
          for name, a in sc.get("also", {}).items()),
        ("stage 1 (affordance)", "none" if not sc.get("affordance") else
         f"{sc['affordance']['source']}: the highest pelvis value at "
         f"{sc['affordance']['pelvis_argmax']}, "
         f"{'on' if sc['affordance']['on_target'] else 'not on'} the target (affordance.png)"),
        ("pipeline time", ", ".join(f"{k} {v:.2f} s" for k, v in sc["timings_s"].items())),
        ("scene outputs", ", ".join(sc["files"])),
    ]
    e = summary["engine"]
    if "skipped" in e:
        rows.append(("data engine", f"skipped: {e['skipped']}"))
    else:
        rows += [("data engine", f"\"{e['text']}\": {e['frames']} frames @ {e['fps']:g} fps, "
                                 f"body {e['body_stature_m']} m, quality checks "
                                 f"{'passed' if e['quality_passed'] else e['quality_failures']}"),
                 ("scores (data engine)", _scores(e["scores"]))]
    s = summary["mocap"]
    if "skipped" in s:
        rows.append(("mocap", f"skipped: {s['skipped']}"))
        return _table(rows + markdown_rows(summary["tasks"]))
    rows += [
        ("mocap take", s["take"]),
        ("frames @ fps", f"{s['frames']} @ {s['fps']:g} ({s['duration_s']} s)"),
        ("standing height", f"{s['standing_height_m']:.3f} m"),
        ("max bone-length std", f"{s['bone_length_std_mm_max']:.3f} mm"),
        ("h3d263 round trip (20 fps)",
         f"{s['h3d263']['frames']} x {s['h3d263']['dim']}; per-joint error mean "
         f"{s['h3d263']['mean_mm']:.6f} mm, max {s['h3d263']['max_mm']:.6f} mm"),
        ("joints66 round trip (30 fps)",
         f"mean {s['joints66']['mean_mm']:.6f} mm, max {s['joints66']['max_mm']:.6f} mm"),
        ("BVH export -> import", f"mean {s['bvh_roundtrip']['mean_mm']:.3f} mm, "
                                 f"max {s['bvh_roundtrip']['max_mm']:.3f} mm"),
    ]
    return _table(rows + markdown_rows(summary["tasks"]))


def _table(rows: list[tuple[str, str]]) -> str:
    lines = ["| quantity | value |", "|---|---|"] + [f"| {k} | {v} |" for k, v in rows]
    return "\n".join(lines) + "\n"


def main(overrides: list[str]) -> dict:
    return run_demo(compose("demo", overrides, DemoConfig))
