"""Offscreen rendering of motions in scenes (pyrender, headless): `render_motion`, `render_frames`
and the `hsi render` command.

The OpenGL platform (EGL, else OSMesa) is chosen once per process by `select_backend`, in
`hsi.render.backend`; the pyrender scenes are built and
drawn by `hsi.render.gl` and the 2-D overlays by `hsi.render.overlay`. None of these modules
imports pyrender or OpenGL at import time.

What is drawn: the scene mesh (flat-shaded, vertex colours; the target object's faces tinted;
with `cutaway`, ceilings and the walls on the camera's side of the motion are left out), the body
of each frame as the capsule proxy of scoring (`hsi.scoring.body_proxy.body_mesh`), ground truth in
a second colour, then 2-D overlays: the pelvis trail and optional skeleton (depth-tested against the
rendered depth, so furniture hides them), a time stamp and a caption band with the text.

Fast path: with a static camera the scene is rendered once (colour and depth); each frame renders
the bodies, in the smallest fixed-size window that holds them in every frame (the same pixels:
the principal point is shifted by the window's offset), as RGBA so the multisampled edge
coverage is kept, and composites them where they are nearer than the scene. Lighting has no
shadows, so a body never changes how the scene looks, and the composite equals the full render
except where a body edge meets a nearer scene edge inside one pixel (one depth sample decides
that pixel). Tested in tests/hsi/render/test_renderer.py; measured figures: README, "Rendering
and export". OSMesa renders single-sampled RGB (no anti-aliasing): there the two paths agree
exactly.
"""

from __future__ import annotations

import os
import sys
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from hsi.render.backend import RenderBackendError, select_backend
from hsi.render.cameras import CameraError, CameraTrack, Intrinsics, make_camera
from hsi.render.config import RenderConfig, RenderError, RenderJob, render_config
from hsi.render.gl import _GL, ZNEAR
from hsi.render.overlay import caption_layer, draw_overlays
from msq.motion import Motion


@dataclass
class RenderCommand:
    """The `hsi render` keys beside the render options of configs/render/default.yaml."""

    motion: str | None = None    # required: a motion file (.npz, .bvh, HumanML3D .npy)
    scene: str | None = None     # required: demo:<name>, .scene.npz, layout .json, mesh, ScanNet
    out: str = "result.mp4"      # .mp4, .gif, or a folder / %06d.png pattern of PNG frames
    sheet: str | None = None     # also a contact-sheet PNG of 8 frames here
    target: str | None = None    # instance id or label of the object to tint
    gt: str | None = None        # a second motion, drawn in the ground-truth colour
    text: str | None = None      # the caption; null = the motion's text
    loader: str = "auto"         # scene_loader plugin (auto: by the scene's form)


COMMAND_KEYS = tuple(f.name for f in fields(RenderCommand))


# -- inputs ------------------------------------------------------------------------------------
def _as_motion(motion: Any, fps: float | None, where: str) -> Motion:
    if isinstance(motion, Motion):
        return motion
    if isinstance(motion, str | os.PathLike):
        from msq.io import read_motion

        return read_motion(motion)
    return Motion(joints=np.asarray(motion), fps=fps or 30.0, meta={"source": where})


def _target_faces(scene: Any, target: int | str | None) -> tuple[np.ndarray, np.ndarray | None]:
    """Faces `(k,)` of the target instance(s) and their box corners `(8m, 3)` (None: none)."""
    if target is None or target == "":
        return np.zeros(0, np.int64), None
    if isinstance(target, str) and target.strip().lstrip("-").isdigit():
        target = int(target)
    if isinstance(target, int):
        try:
            insts = [scene.instance(target)]
        except KeyError as err:
            raise RenderError(str(err).strip("'\"")) from None
    else:
        insts = scene.instances_by_label(target)
        if not insts:
            raise RenderError(f"scene {scene.name!r} has no object labelled {target!r}; labels: "
                              f"{', '.join(scene.labels)}")
    faces = np.concatenate([i.faces for i in insts])
    return faces, np.concatenate([i.obb.corners() for i in insts])


def _cutaway(scene: Any, eye: np.ndarray, focus: np.ndarray) -> np.ndarray:
    """Faces to keep `(F,)`: all but ceilings and wall faces on the camera's side of `focus`
    (horizontally), so a camera outside the room sees in ("dollhouse" view)."""
    from scenes.labels import nyu40_id

    kinds = {i.id: i.nyu40 for i in scene.instances}
    nyu = np.array([kinds.get(int(k), 0) for k in range(-1, max(kinds, default=0) + 1)])
    face_kind = nyu[scene.face_instance + 1]
    side = (scene.mesh.triangles_center[:, :2] - focus[:2]) @ (eye[:2] - focus[:2]) > 0
    return ~((face_kind == nyu40_id("ceiling")) | ((face_kind == nyu40_id("wall")) & side))


# -- jobs and the public API -------------------------------------------------------------------
def _camera(camera: Any, stacked: np.ndarray, k: Intrinsics, fps: float, scene: Any,
            extra: np.ndarray | None, cfg: RenderConfig, margins: tuple) -> CameraTrack:
    if isinstance(camera, CameraTrack):
        if not camera.static and len(camera.poses) != len(stacked):
            raise CameraError(f"camera track has {len(camera.poses)} poses for "
                              f"{len(stacked)} frames")
        return camera
    kind, pose = (camera, cfg.pose) if isinstance(camera, str) else ("pose", camera)
    return make_camera(kind, stacked, k, fps=fps, scene_bounds=scene.bounds, extra=extra,
                       azimuth_deg=cfg.azimuth_deg, elevation_deg=cfg.elevation_deg,
                       margin=margins, smoothing_s=cfg.follow_smoothing_s, pose=pose,
                       eye=cfg.eye, target=cfg.look_at, up=cfg.up)


def prepare(motion: Any, scene: Any, camera: Any = None, config: RenderConfig | None = None, *,
            target: int | str | None = None, gt: Any = None, text: str | None = None,
            fast: bool | None = None, loader: str = "auto") -> RenderJob:
    """Load and check every input (no GL yet); raises before any frame is drawn. A scene given
    by name or path is loaded with the `scene_loader` plugin `loader`."""
    from hsi.plugins import load_scene

    cfg = config or render_config()
    main = _as_motion(motion, cfg.fps, "motion")
    fps = cfg.fps or main.fps
    motions = [main] + ([_as_motion(gt, main.fps, "gt")] if gt is not None else [])
    motions = [m if abs(m.fps - fps) < 1e-9 else m.resample(fps) for m in motions]
    n = max(len(m) for m in motions)  # a shorter motion holds its last pose
    joints = [np.concatenate([m.joints, np.repeat(m.joints[-1:], n - len(m), 0)]).astype(float)
              for m in motions]
    scene = scene if hasattr(scene, "mesh") else load_scene(scene, loader)
    faces, extra = _target_faces(scene, target)
    stacked = np.concatenate(joints, axis=1)  # (T, 22 * bodies, 3); the first body leads
    text = main.text if text is None else text
    caption = caption_layer(text, cfg.width, cfg.height, cfg)
    k = Intrinsics.from_fov(cfg.width, cfg.height, cfg.yfov_deg)
    # fitted cameras keep the body clear of the time stamp and caption band: the margins grow
    # by them and the principal point moves to the middle of what is left
    top = round(cfg.height / 13) if cfg.timestamp else 0
    bottom = cfg.height - caption[0] if caption else 0
    camera = cfg.camera if camera is None else camera
    if isinstance(camera, str) and camera != "pose":
        k = Intrinsics(k.width, k.height, k.fx, k.fy, k.cx, (top + cfg.height - bottom) / 2)
    m = cfg.margin
    margins = (m, m, m + top / cfg.height, m + bottom / cfg.height)
    track = _camera(camera, stacked, k, fps, scene, extra, cfg, margins)
    size = (track.intrinsics.width, track.intrinsics.height)
    if size != (cfg.width, cfg.height):  # a CameraTrack of its own size
        caption = caption_layer(text, *size, cfg)
    focus = (stacked.reshape(-1, 3).min(0) + stacked.reshape(-1, 3).max(0)) / 2
    eye = track.poses[:, :3, 3].mean(0)
    keep = _cutaway(scene, eye, focus) if cfg.cutaway else np.ones(len(scene.mesh.faces), bool)
    if not keep.any():
        raise RenderError(f"scene {scene.name!r}: nothing left to draw after the cutaway")
    bounds = np.stack([np.minimum(scene.bounds[0], stacked.reshape(-1, 3).min(0)),
                       np.maximum(scene.bounds[1], stacked.reshape(-1, 3).max(0))])
    use_fast = (cfg.fast if fast is None else fast) and track.static
    return RenderJob(cfg, scene, joints, fps, track, faces, keep, bounds, caption, use_fast)


def _generate(job: RenderJob) -> Iterator[np.ndarray]:
    gl = _GL(job)
    try:
        for t in range(len(job.joints[0])):
            colour, depth = gl.fast(t) if job.fast else gl.full(t)
            yield draw_overlays(colour, depth, job, t, ZNEAR)
    finally:
        gl.close()


def render_frames(motion: Any, scene: Any, camera: Any = None,
                  config: RenderConfig | None = None, **options: Any) -> Iterator[np.ndarray]:
    """Frames `(H, W, 3)` uint8 of `motion` (a `Motion`, a Motion NPZ path, or joints `(T, 22,
    3)`) in `scene` (a `Scene` or anything `scenes.loaders.load_scene` reads). `camera`: a kind
    of `hsi.render.cameras.KINDS`, a `(4, 4)` camera-to-world pose, or a `CameraTrack` (None: the
    config's). `options`: `target` (instance id or label), `gt` (a second motion, drawn in the
    ground-truth colour), `text` (the caption; default the motion's), `fast` (None: config).
    Inputs are checked and the backend chosen before this returns."""
    job = prepare(motion, scene, camera, config, **options)
    select_backend(job.cfg.backend)
    return _generate(job)


def _check_output(out: Path, video: bool = True) -> None:
    """Fail before rendering if `out` is no video target `write_video` writes, or its folder
    cannot take a new file (a real create, which also catches read-only mounts and root on a
    read-only file system)."""
    if video:
        from hsi.render.video_writer import output_kind

        output_kind(out)
    folder = out if (out.suffix == "" or out.is_dir()) else out.parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if not folder.is_dir():
        raise PermissionError(f"cannot write {out}: {folder} is a file, not a folder")
    try:
        fd, probe = tempfile.mkstemp(prefix=".hsi-render-", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        raise PermissionError(f"cannot write {out}: folder {folder} is not writable "
                              f"({err.strerror or err})") from None


def render_motion(motion: Any, scene: Any, camera: Any = None, out: str | os.PathLike =
                  "result.mp4", config: RenderConfig | None = None, *, progress: bool = True,
                  sheet: str | os.PathLike | None = None, sheet_frames: int = 8,
                  **options: Any) -> Path:
    """Render to `out` (.mp4, .gif, or a folder / `%06d.png` pattern of PNG frames; written
    atomically by `hsi.render.video_writer.write_video`) and return its path; arguments as
    `render_frames`. `sheet`: also write a contact-sheet PNG of `sheet_frames` evenly spaced frames
    there."""
    out = Path(out)
    _check_output(out)
    if sheet:
        _check_output(Path(sheet), video=False)
    job = prepare(motion, scene, camera, config, **options)
    select_backend(job.cfg.backend)
    return _write(job, out, progress, sheet, sheet_frames)


def _write(job: RenderJob, out: Path, progress: bool = True,
           sheet: str | os.PathLike | None = None, sheet_frames: int = 8) -> Path:
    from tqdm import tqdm

    from hsi.render.video_writer import contact_sheet, pick_keyframes, write_video

    n = len(job.joints[0])
    keys = set(pick_keyframes(n, sheet_frames).tolist()) if sheet else set()
    kept: dict[int, np.ndarray] = {}

    def frames() -> Iterator[np.ndarray]:
        for t, frame in enumerate(_generate(job)):
            if t in keys:
                kept[t] = frame
            yield frame

    with tqdm(total=n, desc=f"render {out.name}", unit="frame", disable=not progress) as bar:
        path = write_video(frames(), out, job.fps, progress=bar)
    if sheet:
        order = sorted(kept)
        contact_sheet([kept[t] for t in order], [t / job.fps for t in order], sheet,
                      cols=min(4, len(order)))
    return path


def main(overrides: list[str]) -> Path:
    """`hsi render motion=M.npz|.bvh|.npy scene=S [loader=auto] [camera=...] [out=result.mp4]
    [target=...] [gt=G.npz] [text=...] [sheet=SHEET.png] [render options, e.g. width=320 or
    render.width=320]`; the keys of `RenderCommand` are taken verbatim."""
    from msq.config import ConfigError, compose

    ours = [o for o in overrides if o.partition("=")[0].lstrip("+") in COMMAND_KEYS]
    rest = [o for o in overrides if o not in ours]
    cmd = compose(None, [o.lstrip("+") for o in ours], RenderCommand, name="hsi render")
    missing = [k for k in ("motion", "scene") if not getattr(cmd, k)]
    if missing:
        raise ConfigError(f"hsi render needs {' and '.join(f'{k}=...' for k in missing)}")
    cfg = render_config(rest)
    out = Path(cmd.out or "result.mp4")
    sheet = cmd.sheet or None
    if sheet and Path(sheet).suffix.lower() != ".png":
        raise RenderError(f"sheet={sheet}: a contact sheet is written as .png")
    try:
        _check_output(out)
        if sheet:
            _check_output(Path(sheet), video=False)
        job = prepare(cmd.motion, cmd.scene, None, cfg, target=cmd.target, gt=cmd.gt,
                      text=cmd.text, loader=cmd.loader or "auto")
        backend = select_backend(cfg.backend)
        print(f"hsi render: OpenGL backend {backend.name} ({backend.renderer}; "
              f"{backend.reason})", file=sys.stderr)
        path = _write(job, out, sheet=sheet)
    except (RenderBackendError, OSError) as err:
        raise RenderError(str(err)) from err  # the CLI prints ValueErrors as one-line errors
    print(f"wrote {path}" + (f" and {sheet}" if sheet else ""))
    return path
