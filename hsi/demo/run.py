"""`hsi demo`: the project's main job on its default input (see configs/demo.yaml).

Two parts: the scene pipeline (room -> synthesised motion -> instruction -> scores -> video,
contact sheet and exports), which needs nothing outside the repository, and the mocap pipeline
on a real CMU take (import, both representations and back, BVH round trip); then the motion
tasks of a trained generator bundle (hsi/demo/tasks.py; skipped with a note without one)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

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
    target: str = "sofa"
    start: list[float] = field(default_factory=lambda: [2.2, -1.4])
    seed: int = 0
    width: int = 640
    height: int = 480
    camera: str = "threequarter"
    take: str | None = None
    asf: str | None = None
    fps: float | None = None
    out: str = "outputs/demo"
    plot_frames: int = 6
    tasks_checkpoint: str | None = "checkpoints/msq-t2m"
    tasks: TasksDemoConfig = field(default_factory=TasksDemoConfig)


def _default_take() -> Path:
    path = data_root() / "cmu" / "131_01.bvh"
    if not path.is_file():
        raise FileNotFoundError(
            f"the default take {path} is absent (it ships in ../shared/data beside the project); "
            "pass take=PATH to any BVH file, or take=FILE.amc asf=FILE.asf"
        )
    return path


def _per_joint_error_mm(a: np.ndarray, b: np.ndarray) -> dict[str, float]:
    err = np.linalg.norm(np.asarray(a, np.float64) - np.asarray(b, np.float64), axis=-1) * 1000
    return {"mean_mm": float(err.mean()), "max_mm": float(err.max())}


def run_scene_demo(cfg: DemoConfig, out: Path) -> dict:
    """Synthesise, describe, score, render and export one motion in `cfg.room`."""
    from hsi.export import export
    from hsi.render.config import render_config
    from hsi.render.renderer import render_motion
    from hsi.scoring.scorer import score
    from hsi.synth.language import instruction
    from hsi.synth.parametric_body import BodyShape
    from hsi.synth.quality import check_motion
    from hsi.synth.sequence import walk_and_sit
    from scenes.loaders import load_scene

    rng = np.random.default_rng(cfg.seed)
    room = load_scene(cfg.room)
    seats = room.instances_by_label(cfg.target)
    if not seats:
        raise ValueError(f"room {cfg.room} has no {cfg.target!r}; labels: {room.labels}")
    target = seats[0]
    shape = BodyShape.sample(rng)
    motion = walk_and_sit(room, target.id, shape, rng, start_xy=tuple(cfg.start))
    said = instruction(room, "sit", target.id, rng)
    if said is not None:
        motion = motion.copy(text=said.text)
    quality = check_motion(motion.joints, motion.fps, foot_heights=motion.meta["foot_heights"])
    points = room.points(8192, seed=cfg.seed)
    figures = score(motion, points, points.instance == target.id, action="sit", scene=room)
    render = render_config([f"width={cfg.width}", f"height={cfg.height}"])
    video = render_motion(motion, room, camera=cfg.camera, out=out / "scene.mp4", config=render,
                          sheet=out / "scene_sheet.png", target=target.id, text=motion.text,
                          progress=False)
    files = export(motion, room, out, scores=figures, name="scene_motion")
    return {
        "room": cfg.room, "target": {"id": target.id, "label": target.label},
        "text": motion.text, "frames": motion.num_frames, "fps": motion.fps,
        "body_stature_m": round(float(shape.stature), 3),
        "quality_passed": bool(quality.passed), "quality_failures": list(quality.failures),
        "scores": {k: float(v) for k, v in figures.items()},
        "files": sorted([video.name, "scene_sheet.png", *(p.name for p in files.values())]),
    }


def run_demo(cfg: DemoConfig) -> dict:
    out = Path(cfg.out)
    take: Path | None = None
    if cfg.take:  # a take the user names must exist: say so before minutes of work
        take = Path(cfg.take)
        if not take.is_file():
            raise FileNotFoundError(f"take={take}: no such motion file")
    else:
        try:
            take = _default_take()
        except FileNotFoundError as err:
            skipped = str(err)
    summary = {"scene": run_scene_demo(cfg, out)}
    summary["mocap"] = run_mocap_demo(cfg, take, out) if take else {"skipped": skipped}
    summary["tasks"] = run_motion_tasks(cfg, out)
    _write_summary(out, summary)
    return summary


def run_motion_tasks(cfg: DemoConfig, out: Path) -> dict:
    """The motion-tasks stage (hsi/demo/tasks.py) on the scene stage's room and motion."""
    from scenes.loaders import load_scene

    return run_tasks_demo(cfg.tasks_checkpoint, cfg.tasks, room=load_scene(cfg.room),
                          start_xy=cfg.start, target=cfg.target,
                          scene_npz=out / "scene_motion.npz", out=out,
                          render={"width": cfg.width, "height": cfg.height,
                                  "camera": cfg.camera})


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


def _markdown(summary: dict) -> str:
    sc = summary["scene"]
    f = sc["scores"]
    rows = [
        ("scene", f"{sc['room']}, target {sc['target']['label']} (instance {sc['target']['id']})"),
        ("instruction", sc["text"]),
        ("synthesised motion", f"{sc['frames']} frames @ {sc['fps']:g} fps, body "
                               f"{sc['body_stature_m']} m, quality checks "
                               f"{'passed' if sc['quality_passed'] else sc['quality_failures']}"),
        ("scores", f"goal distance {f['goal_distance']:.3f} m, contact {f['contact']:.3f}, "
                   f"non-collision {f['non_collision']:.4f}, foot skating "
                   f"{f['foot_skating']:.3f} m/s, floor penetration max "
                   f"{f['floor_penetration_max']:.3f} m"),
        ("scene outputs", ", ".join(sc["files"])),
    ]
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
