"""Speed and agreement of the scoring (hsi.scoring.scorer on the capsule proxy) and of the ray
engines.

    python tools/bench_scoring.py [--repeats 20] [--frames 120] [--points 8192]

1. Scoring: a real CMU walk (131_01, resampled to 30 fps, 120 frames; a generated walk when
   ../shared/data is absent) placed in `demo:living_room` so it ends in front of a piece of
   furniture (the clearest straight approach), against
   8192 points of afford-motion's 4 m crop around its trajectory. `hsi.scoring.scorer.score` (k-d
   tree culling + exact capsule distances) is timed per motion, and the same figures are computed
   by a plain reference as HUMANISE does with SMPL-X vertices: per frame, every scene point's
   nearest of 10,000 points sampled on the proxy surface (brute force, torch), signed by that
   sample's normal. The floor and skating figures use only the joints and the scene mesh, the same
   code in both, so they are listed once.
2. Rays: first hits per second against the demo room subdivided to ~414k faces, with Open3D's
   RaycastingScene (Embree 3), trimesh + embreex, and trimesh's pure-Python engine.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from benchlib import best_of, print_table  # noqa: E402

from hsi.scoring import body_proxy as body  # noqa: E402
from hsi.scoring.scorer import ScoreConfig, anchor_frame, score  # noqa: E402
from msq_hsi.paths import data_root  # noqa: E402
from scenes.crop import crop_points, invert  # noqa: E402
from scenes.loaders import load_scene  # noqa: E402
from scenes.query import SceneQuery  # noqa: E402


def _walk(frames: int) -> tuple[str, np.ndarray]:
    """`(frames, 22, 3)` joints of a walk at 30 fps, facing and moving along +y from y = 0."""
    take = data_root() / "cmu" / "131_01.bvh"
    if take.is_file():
        from msq.io import load_bvh

        joints = load_bvh(take).resample(30.0).joints
        speed = np.linalg.norm(np.diff(joints[:, 0, :2], axis=0), axis=1)
        start = int(np.argmax(np.convolve(speed, np.ones(frames - 1), "valid")))  # most walking
        joints = joints[start:start + frames].astype(np.float64)
        source = f"CMU 131_01 frames {start}..{start + frames - 1} at 30 fps"
    else:
        t = np.arange(frames) / 30.0
        joints = np.repeat(body.tpose_joints()[None], frames, 0)
        joints[:, 16:, 2] -= 0.3  # arms lowered a little
        swing = 0.25 * np.sin(2 * np.pi * 0.9 * t)
        for j, sign in ((4, 1), (7, 1), (10, 1), (5, -1), (8, -1), (11, -1)):
            joints[:, j, 1] += sign * swing * (1.0 if j in (7, 8, 10, 11) else 0.5)
        joints[:, :, 1] += 1.2 * t[:, None]
        source = "a generated walk (../shared/data/cmu absent)"
    # face +y: rotate so the net pelvis displacement points along +y, start at the origin
    d = joints[-1, 0, :2] - joints[0, 0, :2]
    angle = np.pi / 2 - np.arctan2(d[1], d[0])
    c, s = np.cos(angle), np.sin(angle)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    joints = joints @ rot.T
    joints[..., :2] -= joints[0, 0, :2]
    return source, joints


def _place(joints: np.ndarray, scene) -> tuple[np.ndarray, str]:
    """The walk moved to end 0.5 m in front of a piece of furniture, facing it: of every piece
    and 16 approach directions, the placement that stays in the room and collides least (the
    straight walk must not cross other furniture)."""
    pts = scene.points(8192, seed=1)
    lo, hi = scene.bounds
    best, best_key = None, None
    for inst in scene.instances:
        if inst.label in ("floor", "wall"):
            continue
        centre = inst.obb.centre[:2]
        for angle in np.arange(16) * np.pi / 8:
            towards = np.array([np.cos(angle), np.sin(angle)])  # object -> person
            local = np.abs(inst.obb.rotation[:2, :2].T @ towards)
            reach = 1.0 / max((local / (inst.obb.extents[:2] / 2)).max(), 1e-9)  # to the box side
            rot = angle - np.pi / 2 + np.pi                       # face the object (-towards)
            c, s = np.cos(rot), np.sin(rot)
            out = joints @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]).T
            out[..., :2] += centre + towards * (reach + 0.5) - out[-1, 0, :2]
            xy = out[:, 0, :2]
            if (xy < lo[:2] + 0.3).any() or (xy > hi[:2] - 0.3).any():
                continue
            fig = score(out, pts, pts.instance == inst.id, "walk", scene=scene.query)
            key = (fig["floor_penetration_max"] > 0.02, -fig["non_collision"], fig["goal_distance"])
            if best_key is None or key < best_key:
                best, best_key = (out, inst), key
    if best is None:
        raise RuntimeError("no placement of the walk fits in the demo room")
    return best[0], best[1]


def reference(joints: np.ndarray, xyz: np.ndarray, mask: np.ndarray, anchor: int,
              threshold: float, n_surface: int = 10_000) -> tuple[dict[str, float], float, float]:
    """HUMANISE-style figures from the nearest proxy surface sample (brute force), and
    the seconds spent sampling and searching."""
    t0 = time.perf_counter()
    surf, normals = body.surface_points(joints, n_surface, seed=0)
    t1 = time.perf_counter()
    p = torch.from_numpy(xyz.astype(np.float32))  # float32 as on HUMANISE's GPU
    contact, free, goal = [], [], float("nan")
    for t in range(len(joints)):
        s = torch.from_numpy(surf[t].astype(np.float32))
        n = torch.from_numpy(normals[t].astype(np.float32))
        idx = torch.cat([torch.cdist(c, s).argmin(dim=1) for c in p.split(2048)])
        offset = p - s[idx]
        dist = offset.norm(dim=1)
        sd = torch.where((offset * n[idx]).sum(1) < 0, dist, -dist).numpy()  # + inside
        contact.append(float((sd > -threshold).any()))
        free.append(float((sd <= 0).mean()))
        if t == anchor % len(joints):
            goal = abs(min(float(sd[mask].max()), 0.0))
    t2 = time.perf_counter()
    figures = {"goal_distance": goal, "contact": float(np.mean(contact)),
               "non_collision": float(np.mean(free))}
    return figures, t1 - t0, t2 - t1


def _rays(repeats: int) -> list[list[object]]:
    import trimesh

    scene = load_scene("demo:living_room")
    verts, faces = scene.mesh.vertices, scene.mesh.faces
    for _ in range(4):
        verts, faces = trimesh.remesh.subdivide(verts, faces)
    mesh = trimesh.Trimesh(verts, faces, process=False)
    rng = np.random.default_rng(0)
    lo, hi = scene.bounds
    n = 200_000
    origins = rng.uniform(lo + [0.2, 0.2, 0.1], hi - [0.2, 0.2, 0.3], size=(n, 3))
    dirs = rng.normal(size=(n, 3))
    rows = []
    reference_hits = None
    for engine, count in (("open3d", n), ("embree", n), ("python", 200)):
        t0 = time.perf_counter()
        q = SceneQuery(mesh, engine=engine)
        q.cast(origins[:1], dirs[:1])  # builds the BVH / intersector
        build = time.perf_counter() - t0
        o, d = origins[:count], dirs[:count]
        seconds = best_of(lambda q=q, o=o, d=d: q.cast(o, d), repeats if count == n else 1)
        hits = q.cast(o, d)
        if reference_hits is None:
            reference_hits = hits
        same = np.isclose(hits.distance, reference_hits.distance[:count], atol=1e-4,
                          equal_nan=True) | (np.isinf(hits.distance)
                                             & np.isinf(reference_hits.distance[:count]))
        label = {"open3d": "Open3D RaycastingScene (Embree 3)",
                 "embree": "trimesh + embreex",
                 "python": "trimesh ray_triangle (pure Python)"}[engine]
        rows.append([label, f"{len(mesh.faces):,}", f"{build:.2f}", f"{count:,}",
                     f"{count / seconds:,.0f}", f"{hits.hit.mean():.3f}", f"{same.mean():.4f}"])
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--frames", type=int, default=120)
    parser.add_argument("--points", type=int, default=8192)
    parser.add_argument("--no-rays", action="store_true")
    args = parser.parse_args()
    source, joints = _walk(args.frames)
    scene = load_scene("demo:living_room")
    joints, target = _place(joints, scene)
    crop, matrix = crop_points(scene.points(60_000, seed=0), joints[:, 0], size=4.0,
                               num_points=args.points, seed=0)
    pts = crop.transformed(invert(matrix))                      # back in the scene frame
    mask = pts.instance == target.id
    action = f"walk to the {target.label}"
    cfg = ScoreConfig()
    query = scene.query
    query.floor_height(np.zeros((1, 2)))                       # build the BVH outside the timing
    fast = score(joints, pts, mask, action, cfg, scene=query)
    t_fast = best_of(lambda: score(joints, pts, mask, action, cfg, scene=query), args.repeats)
    t_plain = best_of(lambda: score(joints, pts, mask, action, cfg), args.repeats)
    ref, t_sample, t_search = reference(joints, pts.xyz.astype(np.float64), mask,
                                        anchor_frame(action, len(joints)), cfg.contact_threshold)
    t_ref = t_sample + t_search
    rows = [["time per motion", f"{t_fast * 1e3:.1f} ms (floor z=0: {t_plain * 1e3:.1f} ms)",
             f"{t_ref:.2f} s (sampling {t_sample:.2f} s + search {t_search:.2f} s)",
             f"{t_ref / t_fast:,.0f}x faster"]]
    for name, unit, scale in (("goal_distance", "cm", 100), ("contact", "%", 100),
                              ("non_collision", "%", 100)):
        diff = abs(fast[name] - ref[name]) * scale
        rows.append([f"{name} ({unit})", f"{fast[name] * scale:.3f}", f"{ref[name] * scale:.3f}",
                     f"|diff| {diff:.3f} {unit}"])
    for name in ("floor_penetration_max", "floor_penetration_mean", "foot_skating"):
        unit = "m/s" if name == "foot_skating" else "m"
        rows.append([f"{name} ({unit})", f"{fast[name]:.4f}", "(same code)", ""])
    print_table(f"Scoring: {source}, {len(joints)} frames walking to the {target.label} (instance"
                f" {target.id}) of demo:living_room; {len(pts)} points of a 4 m crop, "
                f"{mask.sum()} on the target",
                ["", "hsi.scoring.scorer (capsule proxy, k-d tree)",
                 "reference (nearest of 10,000 surface points, brute force)", "ratio / agreement"],
                rows)
    if not args.no_rays:
        print()
        print_table("Ray casting: first hits, random rays inside the subdivided demo room",
                    ["engine", "faces", "build (s)", "rays", "rays / s", "hit fraction",
                     "same distance as Open3D"], _rays(max(3, args.repeats // 4)))


if __name__ == "__main__":
    main()
