"""Contact sheet of random accepted `hsi synth` samples, mixed actions, rendered with
hsi.render.renderer.

    python tools/contact_sheet_synth.py                      # a fresh small set -> docs/
    python tools/contact_sheet_synth.py --data outputs/synth --out docs/synth_samples.png

Each tile is the last frame of a sample (the anchor pose of sit, lie and walk; for stand up the
end of the rise), three-quarter camera, the target object tinted, the pelvis trail drawn,
captioned "<action>: <text>". The samples are drawn per action in turn (seeded), so every
action that the set holds appears.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hsi.render.cameras import facing_azimuth  # noqa: E402
from hsi.render.config import render_config
from hsi.render.renderer import prepare, render_frames
from hsi.render.video_writer import contact_sheet  # noqa: E402
from hsi.synth.dataset import small_dataset  # noqa: E402
from hsi.synth.humanise import SynthDataset  # noqa: E402


def pick(ds: SynthDataset, count: int, rng: np.random.Generator) -> list[int]:
    """`count` sample indices, taking actions in turn (each action's samples shuffled), each
    (scene, target) at most once while others are left."""
    by_action: dict[str, list[int]] = {}
    for i, ann in enumerate(ds.annotations):
        by_action.setdefault(ann.action, []).append(i)
    queues = {a: [int(i) for i in rng.permutation(v)] for a, v in sorted(by_action.items())}
    chosen: list[int] = []
    seen: set[tuple[str, int]] = set()

    def key(i: int) -> tuple[str, int]:
        return ds.annotations[i].scene_id, ds.annotations[i].object_id

    while len(chosen) < count and any(queues.values()):
        for queue in queues.values():
            if queue and len(chosen) < count:
                fresh = [i for i in queue if key(i) not in seen]
                i = fresh[0] if fresh else queue[0]
                queue.remove(i)
                chosen.append(i)
                seen.add(key(i))
    return chosen


def _hidden(s: Any, eye: np.ndarray, joints: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """`(22,)` bool: joints behind something drawn other than the target, seen from `eye`;
    rays pass through the faces the cutaway leaves out (the walls nearest the camera)."""
    origin = np.repeat(eye[None], len(joints), 0)
    hidden = np.zeros(len(joints), bool)
    todo = np.ones(len(joints), bool)
    for _ in range(4):
        rays = joints - origin
        hits = s.scene.query.cast(origin, rays)
        face = np.where(hits.hit, hits.face, 0)
        before = todo & hits.hit & (hits.distance < np.linalg.norm(rays, axis=1) - 0.1)
        drawn = keep[face] & (s.scene.face_instance[face] != s.target_id)
        hidden |= before & drawn
        todo = before & ~keep[face]  # through a left-out wall: look on beyond it
        if not todo.any():
            break
        origin = np.where(todo[:, None], hits.point + 1e-3 * rays / np.linalg.norm(
            rays, axis=1, keepdims=True), origin)
    return hidden


def view(s: Any, cfg: Any) -> Any:
    """The render config whose camera sees most of the last pose: three-quarter views around
    the body's facing (walks from the side first: in front of a walker its target hides it),
    scored by the joints that furniture other than the target hides (rays from the eye)."""
    base = facing_azimuth(s.motion.joints[-15:])
    offsets = (100, -100, 35, -35) if s.action == "walk" else (35, -35, 100, -100)
    joints = s.motion.joints[-1].astype(np.float64)
    best: tuple[int, Any] | None = None
    for off in offsets:
        c = replace(cfg, azimuth_deg=base + off)
        job = prepare(s.motion, s.scene, config=c, target=s.target_id)
        hidden = _hidden(s, job.track.poses[-1][:3, 3], joints, job.keep)
        if best is None or hidden.sum() < best[0]:
            best = (int(hidden.sum()), c)
        if best[0] == 0:
            break
    return best[1]  # type: ignore[index]


def main(argv: list[str] | None = None) -> Path:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", help="an `hsi synth` folder (default: make the small preset)")
    ap.add_argument("--out", default="docs/synth_samples.png")
    ap.add_argument("--count", type=int, default=12)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--size", default="320x240", help="tile WIDTHxHEIGHT in pixels")
    args = ap.parse_args(argv)
    width, height = (int(v) for v in args.size.split("x"))
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(args.data) if args.data else small_dataset(Path(tmp) / "small", args.seed)
        ds = SynthDataset(root, "all")
        chosen = pick(ds, args.count, np.random.default_rng(args.seed))
        # 6 fps is enough for the trail; captions go under the tiles, not into them
        cfg = render_config([f"width={width}", f"height={height}", "fps=6", "caption=false",
                             "timestamp=false"])
        frames, labels = [], []
        for i in chosen:
            s = ds[i]
            camera = view(s, cfg)
            *_, last = render_frames(s.motion, s.scene, config=camera, target=s.target_id)
            frames.append(last)
            labels.append(f"{s.action}: {s.text}")
            print(f"{s.annotation.motion_id} {s.scene_id} {s.action}: {s.text}")
        title = (f"hsi synth: {len(chosen)} random accepted samples of {len(ds)} "
                 f"({len(ds.scene_ids)} procedural rooms), seed {args.seed}")
        path = contact_sheet(frames, None, args.out, cols=4, title=title, labels=labels)
    print(f"wrote {path}")
    return path


if __name__ == "__main__":
    main()
