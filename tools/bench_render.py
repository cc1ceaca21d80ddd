"""Benchmark of `hsi.render.renderer`: a 120-frame 640x480 video of a walk through a 300k-face
scene, the full render (scene + body every frame) against the fast path (scene once, body
composited by depth), in the same run. Prints a markdown table (tools/benchlib.print_table).

The scene is demo:living_room with its faces subdivided (vertex colours and instances carried
over) until it has `--faces` triangles. Times include everything after loading: camera fit,
GL upload, every frame, the overlays and (row "+ mp4") H.264 encoding through
hsi.render.video_writer.

    .venv/bin/python tools/bench_render.py [--faces 300000] [--frames 120] [--size 640x480]
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hsi.render.backend import select_backend
from hsi.render.config import render_config
from hsi.render.renderer import render_frames, render_motion
from hsi.scoring.body_proxy import tpose_joints  # noqa: E402
from msq.motion import Motion  # noqa: E402
from scenes.loaders import load_scene  # noqa: E402
from scenes.scene import Instance, Scene  # noqa: E402
from tools.benchlib import print_table  # noqa: E402


def big_scene(faces: int) -> Scene:
    """demo:living_room subdivided to about `faces` triangles (largest faces split first, each
    into 4, so the count is reached within 3)."""
    import trimesh

    base = load_scene("demo:living_room")
    v, f = np.asarray(base.mesh.vertices), np.asarray(base.mesh.faces)
    colour, inst = base.vertex_colors.astype(np.float64), base.face_instance.copy()
    while len(f) < faces:
        need = (faces - len(f) + 2) // 3  # splitting one face adds 3
        area = trimesh.triangles.area(v[f])
        mask = np.zeros(len(f), bool)
        mask[np.argsort(-area)[:need]] = True
        v, f, attrs = trimesh.remesh.subdivide(v, f, np.flatnonzero(mask),
                                               vertex_attributes={"colour": colour})
        colour = attrs["colour"]
        inst = np.concatenate([inst[~mask], np.repeat(inst[mask], 4)])  # subdivide's order
    mesh = trimesh.Trimesh(v, f, vertex_colors=colour.round().astype(np.uint8), process=False)
    instances = [Instance(id=i.id, label=i.label, nyu40=i.nyu40, faces=np.flatnonzero(inst == i.id))
                 for i in base.instances]
    return Scene(mesh, instances, name=f"living_room_{len(f)}")


def walk(frames: int, fps: float = 30.0) -> Motion:
    """A body walking diagonally across the room, legs and arms swinging (joints (T, 22, 3))."""
    t = np.arange(frames) / fps
    base = tpose_joints()
    arms = [13, 14, 16, 17, 18, 19, 20, 21]  # arms down along the body
    for j in arms:
        side = np.sign(base[j, 0])
        reach = abs(base[j, 0]) - 0.15
        base[j] = [side * 0.19, base[j, 1], base[j, 2] - max(reach, 0) * 0.9]
    joints = np.repeat(base[None], frames, 0)
    phase = 2 * np.pi * 1.0 * t  # one stride a second
    for j, sign in ((4, 1), (7, 1), (10, 1), (5, -1), (8, -1), (11, -1)):
        joints[:, j, 1] += sign * 0.25 * np.sin(phase) * (0.5 if j in (4, 5) else 1.0)
    for j, sign in ((18, -1), (20, -1), (19, 1), (21, 1)):
        joints[:, j, 1] += sign * 0.15 * np.sin(phase)
    start, end = np.array([-2.2, -1.6, 0.0]), np.array([1.2, 0.9, 0.0])
    heading = np.arctan2(*(end - start)[[0, 1]][::-1]) - np.pi / 2  # body faces +y at yaw 0
    c, s = np.cos(heading), np.sin(heading)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    path = start + (t / t[-1])[:, None] * (end - start)
    return Motion(joints=joints @ rot.T + path[:, None], fps=fps, text="walk across the room "
                  "towards the table")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--faces", type=int, default=300_000)
    parser.add_argument("--frames", type=int, default=120)
    parser.add_argument("--size", default="640x480")
    parser.add_argument("--camera", default="threequarter")
    args = parser.parse_args()
    width, height = (int(x) for x in args.size.split("x"))
    scene = big_scene(args.faces)
    motion = walk(args.frames)
    cfg = render_config([f"width={width}", f"height={height}"])
    backend = select_backend()
    print(f"scene: {scene}; backend {backend.name} ({backend.renderer}; {backend.reason})\n")

    rows, fps = [], {}
    with tempfile.TemporaryDirectory() as tmp:
        runs = (("full render -> mp4", False, True), ("fast path -> mp4", True, True),
                ("fast path, frames only", True, False))
        for label, fast, video in runs:
            wall, cpu = time.perf_counter(), _cpu()
            if video:
                render_motion(motion, scene, args.camera, Path(tmp) / f"{fast}.mp4", cfg,
                              target="table", fast=fast, progress=False)
            else:
                for _ in render_frames(motion, scene, args.camera, cfg, target="table",
                                       fast=fast):
                    pass
            wall, cpu = time.perf_counter() - wall, _cpu() - cpu
            fps.setdefault(fast, args.frames / wall)
            rows.append([label, args.frames, f"{wall:.1f}", f"{args.frames / wall:.1f}",
                         f"{1000 * cpu / args.frames:.0f}"])
    rows.append(["fast / full (mp4)", "", "", f"{fps[True] / fps[False]:.1f}x", ""])
    print_table(f"hsi render: {args.frames} frames {width}x{height}, {len(scene.mesh.faces)} "
                f"faces, camera {args.camera}, backend {backend.name}",
                ["path", "frames", "wall s", "fps", "CPU ms / frame"], rows)
    print(f"\nload average over the run: {os.getloadavg()[0]:.2f} (other work on the machine "
          "slows the wall-clock figures; CPU ms / frame counts this process, its threads and "
          "ffmpeg)")


def _cpu() -> float:
    """CPU seconds of this process (all threads, llvmpipe's included) and its finished children
    (ffmpeg)."""
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(
        resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime

if __name__ == "__main__":
    main()
