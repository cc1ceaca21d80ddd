"""Align the real CMU takes of ../shared/data/cmu into procedural rooms and draw a contact sheet.

    python tools/align_cmu.py [--rooms 60] [--per-take 2] [--out docs/cmu_alignment.png]
                              [--json docs/cmu_alignment.json] [--no-render]

Each take is loaded at its true rate (SOURCES.md; 19_14 at 60 fps, see below), resampled to
30 fps, cut to the clip of its action (`hsi.synth.segments.action_clip`) and aligned with
`hsi.synth.align.align_motion` into the rooms `scenes.procedural.generate_scene(0 .. rooms-1)`
(default room types). Printed per take and action: in how many rooms the take had a target at
all (a support of a height it can rest on, for sit and lie), how many accepted a placement
(within `tries` of configs/synth/align.yaml), the mean tries of the accepted ones, their
alignment errors (`hsi.synth.align.placement_errors`) and the rejection reasons. The sheet shows
up to 12 accepted placements (`--per-take` of each), each rendered by `hsi.render.renderer` at its
anchor frame with the target tinted and a HUMANISE-like sentence (`hsi.synth.language.instruction`);
`--no-render`, or a missing GL backend, draws a matplotlib top-down view instead.

19_14's rate: the header says 120 fps; at 120 its gait has double support at 4.9 steps/s
(walking never exceeds ~3), at 60 fps it is a 2.4 steps/s jog and its rise from the seat takes
1.7 s (sit-to-stand studies: 1-2.5 s); `hsi.synth.realism.REAL_FPS` gives it the same rate.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from hsi.synth.align import align_motion, placement_errors, prepare_scene
from hsi.synth.config import AlignConfig
from hsi.synth.language import instruction  # noqa: E402
from hsi.synth.segments import action_clip, segment_motion  # noqa: E402
from msq.io import load_bvh  # noqa: E402
from msq_hsi.paths import data_root  # noqa: E402
from scenes.procedural import generate_scene  # noqa: E402

# take, true fps, action, frames of lead before a sit/lie segment (None: from the take's start),
# seconds kept at the end of a walk clip (None: all)
TAKES = (("74_12", 60.0, "sit", None, None), ("19_14", 60.0, "sit", 0, None),
         ("19_14", 60.0, "stand up", None, None), ("140_09", 120.0, "lie", None, None),
         ("131_01", 120.0, "walk", None, 4.0), ("131_02", 120.0, "walk", None, 4.0))


def load_clip(cmu: Path, take: str, fps: float, action: str, lead: int | None,
              last_s: float | None):
    motion = load_bvh(cmu / f"{take}.bvh", fps=fps).resample(30.0)
    a, b = action_clip(segment_motion(motion), action, len(motion), lead=lead)
    if last_s is not None:
        a = max(a, b - round(last_s * motion.fps))
    return motion.slice(a, b), (a, b)


def sweep(clip, action: str, rooms: list, cfg: AlignConfig, seed: int) -> dict:
    reasons: Counter = Counter()
    accepted, with_target = [], 0
    for k, (room_seed, scene) in enumerate(rooms):
        before = reasons["no target"]
        rng = np.random.default_rng([seed, room_seed, k])
        p = align_motion(clip, action, scene, rng, config=cfg, reasons=reasons)
        with_target += reasons["no target"] == before
        if p is not None:
            accepted.append((room_seed, p, placement_errors(p, scene, cfg)))
    return {"reasons": reasons, "accepted": accepted, "with_target": with_target}


def _mean(values: list[float]) -> float:
    return float(np.mean(values)) if values else float("nan")


def summary(take: str, action: str, span: tuple[int, int], res: dict, rooms: int) -> dict:
    acc = res["accepted"]
    errs = [e for _, _, e in acc]
    out = {"take": take, "action": action, "clip_30fps": list(span), "rooms": rooms,
           "rooms_with_target": res["with_target"], "accepted": len(acc),
           "mean_tries": _mean([p.tries for _, p, _ in acc]),
           "reasons": dict(res["reasons"].most_common())}
    for key in ("height_error", "outside", "facing_error", "axis_error", "distance"):
        vals = [abs(e[key]) for e in errs if key in e]
        if vals:
            out[f"mean_abs_{key}"], out[f"max_abs_{key}"] = _mean(vals), float(max(vals))
    out["mean_non_collision"] = _mean([p.scores["non_collision"] for _, p, _ in acc])
    out["mean_goal_distance"] = _mean([p.scores["goal_distance"] for _, p, _ in acc])
    return out


def render_cell(p, scene, text: str, size: tuple[int, int]) -> np.ndarray:
    from hsi.render.config import render_config
    from hsi.render.renderer import render_frames

    cfg = render_config([f"width={size[0]}", f"height={size[1]}"])
    motion = p.motion.resample(5.0) if p.motion.fps > 5 else p.motion
    if p.anchor == 0:  # stand up: the seated first frame
        motion = motion.slice(0, 1)
    frames = list(render_frames(motion, scene, "threequarter", cfg, target=p.target_id,
                                text=text))
    return frames[-1]


def topdown_cell(p, scene, text: str, size: tuple[int, int]) -> np.ndarray:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(size[0] / 100, size[1] / 100), dpi=100)
    for inst in scene.instances:
        if inst.nyu40 in (1, 2):
            continue
        c = inst.obb.corners()[::2, :2][[0, 1, 3, 2, 0]]
        colour = "orange" if inst.id == p.target_id else "grey"
        ax.fill(c[:, 0], c[:, 1], color=colour, alpha=0.5)
    b = scene.bounds
    ax.plot([b[0, 0], b[1, 0], b[1, 0], b[0, 0], b[0, 0]],
            [b[0, 1], b[0, 1], b[1, 1], b[1, 1], b[0, 1]], "k-", lw=1)
    j = p.motion.joints
    ax.plot(j[:, 0, 0], j[:, 0, 1], "r-", lw=1)
    pose = j[p.anchor]
    for a, c in ((0, 12), (12, 15), (1, 4), (2, 5), (4, 7), (5, 8), (16, 18), (17, 19)):
        ax.plot(pose[[a, c], 0], pose[[a, c], 1], "b-", lw=2)
    ax.set_aspect("equal")
    ax.set_title(text, fontsize=7)
    ax.axis("off")
    fig.canvas.draw()
    img = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    return img


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rooms", type=int, default=60)
    ap.add_argument("--per-take", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="docs/cmu_alignment.png")
    ap.add_argument("--json", default="docs/cmu_alignment.json")
    ap.add_argument("--no-render", action="store_true")
    ap.add_argument("--size", type=int, nargs=2, default=(360, 270))
    args = ap.parse_args(argv)
    cmu = data_root() / "cmu"
    if not cmu.is_dir():
        print(f"align_cmu: {cmu} is absent (the real CMU takes are needed)", file=sys.stderr)
        return 1
    cfg = AlignConfig.load()
    t0 = time.time()
    rooms = [(s, generate_scene(s)) for s in range(args.rooms)]
    for _, scene in rooms:
        prepare_scene(scene, cfg)
    print(f"{len(rooms)} procedural rooms prepared in {time.time() - t0:.1f} s")
    rows, cells = [], []
    for take, fps, action, lead, last_s in TAKES:
        clip, span = load_clip(cmu, take, fps, action, lead, last_s)
        t1 = time.time()
        res = sweep(clip, action, rooms, cfg, args.seed)
        row = summary(take, action, span, res, len(rooms))
        row["seconds_per_room"] = (time.time() - t1) / len(rooms)
        rows.append(row)
        cells += [(take, action, s, p) for s, p, _ in res["accepted"][:args.per_take]]
        print(f"{take:>6} {action:<8} clip {span[0]:>3}-{span[1]:<3} rooms with a target "
              f"{row['rooms_with_target']:>2}/{len(rooms)}, accepted {row['accepted']:>2} "
              f"(mean tries {row['mean_tries']:.1f}), {row['seconds_per_room']:.2f} s/room; "
              + ", ".join(f"{k} {v:.3f}" for k, v in row.items() if k.startswith("mean_abs")))
        print(f"{'':>16}rejections: {row['reasons']}")
    scenes = dict(rooms)
    images, labels = [], []
    rng = np.random.default_rng(args.seed)
    use_gl = not args.no_render
    for take, action, room_seed, p in cells[:12]:
        scene = scenes[room_seed]
        ins = instruction(scene, action, p.target_id, rng, allow_ambiguous=True)
        text = ins.text + ("" if ins.unique else " (not unique)")
        image = None
        if use_gl:
            try:
                image = render_cell(p, scene, text, tuple(args.size))
            except Exception as err:  # no GL backend: fall back for the rest of the sheet
                print(f"render failed ({err}); drawing top-down views instead")
                use_gl = False
        if image is None:
            image = topdown_cell(p, scene, text, tuple(args.size))
        images.append(image)
        labels.append(f"{take} {action}, room {room_seed}, {p.target_label}, {p.tries} tries")
    if images:
        from hsi.render.video_writer import contact_sheet

        h = min(i.shape[0] for i in images)
        w = min(i.shape[1] for i in images)
        contact_sheet([i[:h, :w] for i in images], None, args.out, cols=4, labels=labels,
                      title="Real CMU takes aligned into procedural rooms (hsi.synth.align)")
        print(f"wrote {args.out} ({len(images)} placements, "
              f"{'hsi.render.renderer' if use_gl else 'matplotlib top-down'})")
    record = {"command": " ".join(["python", "tools/align_cmu.py", *(argv or sys.argv[1:])]),
              "config": cfg.__dict__, "rows": rows,
              "sheet": [{"take": t, "action": a, "room_seed": s, **p.to_dict()}
                        for t, a, s, p in cells[:12]]}
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(record, indent=1, default=float) + "\n")
    print(f"wrote {args.json}; {time.time() - t0:.0f} s in all")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
