"""hsi.render.renderer: a known body in a known scene lands where the camera intrinsics say, the
fast path matches the full render, videos read back with the right frame count / size / fps, and
every bad input fails clearly without leaving a half-written video. Small images, few frames."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

from hsi.render.backend import BACKENDS, RenderBackendError, select_backend
from hsi.render.cameras import CameraError
from hsi.render.config import RenderError, render_config
from hsi.render.renderer import prepare, render_frames, render_motion
from hsi.render.video_writer import read_video_info
from hsi.scoring import body_proxy
from hsi.scoring.body_proxy import tpose_joints
from msq.config import ConfigError
from msq.motion import Motion, MotionError
from msq_hsi.paths import CHECKOUT as REPO
from scenes.scene import Scene

PLAIN = ["width=160", "height=120", "trail=false", "caption=false", "timestamp=false",
         "colours.body=[1.0,0.0,0.0]", "colours.gt_body=[0.0,0.0,1.0]"]
FLOOR_RGB, BOX_RGB = (40, 200, 60), (128, 128, 128)


@pytest.fixture(scope="module")
def floor_scene() -> Scene:
    """A 4 x 4 m green floor centred on the origin and a grey 0.5 m box at (-1, -1)."""
    floor = trimesh.creation.box([4.0, 4.0, 0.02])
    floor.apply_translation([0, 0, -0.01])
    box = trimesh.creation.box([0.5, 0.5, 0.5])
    box.apply_translation([-1, -1, 0.25])
    mesh = trimesh.util.concatenate([floor, box])
    colours = np.array([FLOOR_RGB] * len(floor.vertices) + [BOX_RGB] * len(box.vertices))
    mesh.visual.vertex_colors = np.column_stack([colours, np.full(len(colours), 255)])
    n = len(floor.faces)
    return Scene(mesh, [("floor", np.arange(n)), ("box", np.arange(n, len(mesh.faces)))],
                 name="floor_4m")


@pytest.fixture(scope="module")
def living_room() -> Scene:
    from scenes.loaders import load_scene

    return load_scene("demo:living_room")


def standing(x: float, y: float, frames: int = 3, fps: float = 30.0) -> Motion:
    """The T-pose with its pelvis over (x, y)."""
    j = tpose_joints() + [x, y, 0.0]
    return Motion(joints=np.repeat(j[None], frames, 0), fps=fps, text="stand still")


def walking(frames: int = 6) -> Motion:
    t = np.linspace(0, 1, frames)[:, None, None]
    return Motion(joints=tpose_joints()[None] + [-1.5, -0.5, 0] + t * [2.5, 0.5, 0], fps=30,
                  text="walk to the table")


def is_red(px: np.ndarray) -> np.ndarray:
    """Body-coloured (lit pure red): `(..., 3)` uint8 -> `(...)` bool."""
    r, g, b = np.moveaxis(px.astype(int), -1, 0)
    return (r > 120) & (r > 2 * g) & (r > 2 * b)


def is_floor(px: np.ndarray) -> np.ndarray:
    r, g, b = np.moveaxis(px.astype(int), -1, 0)
    return (g > 100) & (g > 1.5 * r) & (g > 1.5 * b)


def test_backend_is_chosen_and_reported() -> None:
    backend = select_backend()
    assert backend.name in BACKENDS or os.environ.get("PYOPENGL_PLATFORM")
    assert backend.renderer and backend.reason
    assert select_backend() is backend  # once per process


@pytest.mark.parametrize("camera", ["threequarter", "topdown"])
def test_body_appears_where_the_pelvis_projects(floor_scene: Scene, camera: str) -> None:
    motion = standing(1.0, 0.5)
    cfg = render_config(PLAIN)
    track = prepare(motion, floor_scene, camera, cfg).track
    frame = next(iter(render_frames(motion, floor_scene, track, cfg)))
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
    (u, v), depth = track.project(motion.joints[0, 0], 0)
    assert depth > 0 and is_red(frame[int(v), int(u)])
    # every body-coloured pixel lies within the projected joints grown by the capsule radius
    red = np.argwhere(is_red(frame))  # (row, col)
    uv, z = track.project(motion.joints[0], 0)
    reach = track.intrinsics.fx * 0.16 / z.min() + 1
    # floor points in the image, away from every projected joint, show the floor colour
    grid = np.stack(np.meshgrid(np.linspace(-1.8, 1.8, 13), np.linspace(-1.8, 1.8, 13)), -1)
    floor = np.concatenate([grid.reshape(-1, 2), np.zeros((169, 1))], 1)
    floor = floor[np.abs(floor[:, :2] + 1).max(1) > 0.45]  # not the box (or its side)
    fuv, _ = track.project(floor, 0)
    far = (np.linalg.norm(fuv[:, None] - uv[None], axis=-1).min(1) > 2 * reach) & \
        (fuv >= 2).all(1) & (fuv[:, 0] < 158) & (fuv[:, 1] < 118)
    assert far.sum() >= 3
    assert all(is_floor(frame[int(v), int(u)]) for u, v in fuv[far])
    assert len(red) > 20
    lo, hi = uv.min(0) - reach, uv.max(0) + reach
    assert (red[:, ::-1] >= lo).all() and (red[:, ::-1] <= hi).all()


def test_marker_centroid_matches_projection(floor_scene: Scene) -> None:
    """The grey box seen from a user pose: its pixels' centroid is where the camera model
    projects the box's visible top centre (within 1.5 px)."""
    cfg = render_config([*PLAIN, "camera=pose", "eye=[-1.0,-1.0,4.0]", "look_at=[-1.0,-0.99,0.0]"])
    motion = standing(1.5, 1.5)
    track = prepare(motion, floor_scene, None, cfg).track
    frame = next(iter(render_frames(motion, floor_scene, None, cfg)))
    rgb = frame.astype(int)
    grey = np.argwhere((np.abs(rgb - rgb[..., :1]) < 12).all(-1) & (rgb[..., 1] < 235)
                       & (rgb[..., 1] > 60))  # the lit box: neither floor, body nor background
    (u, v), _ = track.project(np.array([-1.0, -1.0, 0.5]), 0)
    assert abs(grey[:, 1].mean() + 0.5 - u) < 1.5 and abs(grey[:, 0].mean() + 0.5 - v) < 1.5


def test_ground_truth_and_target_colours(floor_scene: Scene) -> None:
    cfg = render_config([*PLAIN, "camera=topdown"])
    motion, gt = standing(1.0, 0.5), standing(-1.0, 1.0)
    job = prepare(motion, floor_scene, None, cfg, gt=gt, target="box")
    frame = next(iter(render_frames(motion, floor_scene, job.track, cfg, gt=gt, target="box")))
    (u, v), _ = job.track.project(gt.joints[0, 0], 0)
    blue = frame[int(v), int(u)]
    assert blue[2] > 120 and blue[2] > 2 * blue[0]
    (u, v), _ = job.track.project(np.array([-1.0, -1.0, 0.5]), 0)
    tinted = frame[int(v), int(u)].astype(int)
    plain = next(iter(render_frames(motion, floor_scene, job.track, cfg)))[int(v), int(u)]
    assert abs(int(plain[0]) - int(plain[2])) < 10         # grey box without a target
    assert tinted[0] - tinted[2] > 60                       # yellow-tinted as the target
    with pytest.raises(RenderError, match="no object labelled 'sofa'.*box, floor"):
        prepare(motion, floor_scene, None, cfg, target="sofa")


@pytest.mark.parametrize("camera", ["threequarter", "topdown"])
def test_fast_path_matches_full_render(living_room: Scene, camera: str) -> None:
    cfg = render_config(["width=160", "height=120", "skeleton=true"])
    motion = walking(6)
    fast = np.stack(list(render_frames(motion, living_room, camera, cfg, target="table",
                                       fast=True))).astype(int)
    full = np.stack(list(render_frames(motion, living_room, camera, cfg, target="table",
                                       fast=False))).astype(int)
    diff = np.abs(fast - full)
    # measured: mean 0.008 / 255, 0.04 % of pixels over 10 / 255 (edges of the body against
    # nearer furniture, where one depth sample decides a partly covered pixel)
    assert diff.mean() < 2.0
    assert (diff.max(-1) > 10).mean() < 0.01


def test_mp4_reads_back(tmp_path: Path, floor_scene: Scene) -> None:
    cfg = render_config(["width=160", "height=120"])
    out = render_motion(walking(7), floor_scene, "follow", tmp_path / "walk.mp4", cfg,
                        progress=False)
    assert out == tmp_path / "walk.mp4"
    assert read_video_info(out) == {"frames": 7, "width": 160, "height": 120, "fps": 30.0}
    gif = render_motion(walking(4), floor_scene, "topdown", tmp_path / "walk.gif", cfg,
                        progress=False)
    assert read_video_info(gif)["frames"] == 4
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_fps_resamples(tmp_path: Path, floor_scene: Scene) -> None:
    cfg = render_config(["width=96", "height=64", "fps=15"])
    out = render_motion(walking(9), floor_scene, "topdown", tmp_path / "a.mp4", cfg,
                        progress=False)  # 8 / 30 s at 15 fps: 5 frames
    assert read_video_info(out) == {"frames": 5, "width": 96, "height": 64, "fps": 15.0}


def test_cli(tmp_path: Path, floor_scene: Scene, capsys: pytest.CaptureFixture) -> None:
    from hsi.cli import main

    motion = walking(4).save(tmp_path / "m.npz")
    scene = floor_scene.save(tmp_path / "floor")
    out = tmp_path / "out" / "r.mp4"
    sheet = tmp_path / "sheet.png"
    assert main(["render", f"motion={motion}", f"scene={scene}", f"out={out}", "camera=topdown",
                 "width=96", "render.height=64", "target=box", f"sheet={sheet}"]) == 0
    assert read_video_info(out)["frames"] == 4
    import imageio.v3 as iio

    assert iio.imread(sheet).shape[1] > 4 * 96  # 4 key frames side by side
    assert "OpenGL backend" in capsys.readouterr().err
    assert main(["render", f"scene={scene}"]) == 1
    assert "needs motion=" in capsys.readouterr().err


# -- bad input -----------------------------------------------------------------------------------
def _npz(path: Path, joints: np.ndarray) -> Path:
    np.savez(path, joints=joints, fps=30.0, text="", meta=json.dumps({}))
    return path


def test_nan_and_empty_motions(tmp_path: Path, floor_scene: Scene) -> None:
    nan = standing(0, 0).joints.copy()
    nan[1, 5] = np.nan
    out = tmp_path / "x.mp4"
    with pytest.raises(MotionError, match="NaN or inf, first at frame 1"):
        render_motion(_npz(tmp_path / "nan.npz", nan), floor_scene, out=out, progress=False)
    with pytest.raises(MotionError, match="zero frames"):
        render_motion(_npz(tmp_path / "empty.npz", np.zeros((0, 22, 3))), floor_scene, out=out)
    with pytest.raises(MotionError, match="zero frames"):
        render_frames(np.zeros((0, 22, 3)), floor_scene)
    assert not out.exists()


def test_missing_scene_and_bad_cameras(tmp_path: Path, floor_scene: Scene) -> None:
    with pytest.raises(FileNotFoundError, match="scene not found: .*nowhere.ply"):
        render_motion(standing(0, 0), tmp_path / "nowhere.ply", out=tmp_path / "x.mp4")
    cfg = render_config(["camera=pose", "eye=[1.0,1.0,1.0]", "look_at=[1.0,1.0,1.0]"])
    with pytest.raises(CameraError, match="coincide"):
        render_frames(standing(0, 0), floor_scene, config=cfg)
    with pytest.raises(CameraError, match="rigid"):
        render_frames(standing(0, 0), floor_scene, np.zeros((4, 4)))
    for bad, match in (("yfov_deg=0", "yfov"), ("width=0", "resolution"),
                       ("camera=fisheye", "unknown camera"), ("margin=0.7", "margin")):
        with pytest.raises((ConfigError, CameraError, RenderError), match=match):
            render_config([bad])
    assert not (tmp_path / "x.mp4").exists()


def _unwritable(tmp_path: Path) -> Path:
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o555)
    try:
        (folder / "probe").touch()
    except OSError:
        return folder
    (folder / "probe").unlink()  # root ignores modes: use a file system that refuses files
    for candidate in (Path("/sys/kernel"), Path("/proc/sys")):
        try:
            (candidate / "hsi-probe").touch()
        except OSError:
            return candidate
    pytest.skip("no unwritable folder available to this user")


def test_read_only_output_folder(tmp_path: Path, floor_scene: Scene) -> None:
    folder = _unwritable(tmp_path)
    with pytest.raises(PermissionError, match="not writable"):
        render_motion(standing(0, 0), floor_scene, out=folder / "x.mp4", progress=False)
    assert not (folder / "x.mp4").exists()


def test_failure_mid_render_leaves_nothing(tmp_path: Path, floor_scene: Scene,
                                           monkeypatch: pytest.MonkeyPatch) -> None:
    real, calls = body_proxy.body_mesh, []

    def flaky(joints: np.ndarray, **kw: int) -> trimesh.Trimesh:
        calls.append(1)
        if len(calls) == 3:
            raise RuntimeError("boom at frame 2")
        return real(joints, **kw)

    monkeypatch.setattr(body_proxy, "body_mesh", flaky)
    cfg = render_config(["width=96", "height=64"])
    with pytest.raises(RuntimeError, match="boom"):
        render_motion(walking(5), floor_scene, "topdown", tmp_path / "x.mp4", cfg, progress=False)
    assert list(tmp_path.iterdir()) == []


def _run(code: str, env: dict[str, str]) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], cwd=REPO, env=env, capture_output=True,
                          text=True, timeout=120)


def test_no_working_backend(tmp_path: Path, floor_scene: Scene) -> None:
    """Simulated in fresh processes: a bogus PYOPENGL_PLATFORM is honoured and reported; with
    none set, every candidate that fails is listed with its error."""
    motion = walking(3).save(tmp_path / "m.npz")
    scene = floor_scene.save(tmp_path / "floor")
    out = tmp_path / "r.mp4"
    env = {k: v for k, v in os.environ.items() if k != "PYOPENGL_PLATFORM"}
    proc = _run(f"import sys; from hsi.cli import main; sys.exit(main(['render', "
                f"'motion={motion}', 'scene={scene}', 'out={out}', 'width=64', 'height=48']))",
                dict(env, PYOPENGL_PLATFORM="bogus"))
    assert proc.returncode == 1, proc.stderr
    assert "hsi render: error: no working OpenGL backend" in proc.stderr
    assert "bogus:" in proc.stderr and "PYOPENGL_PLATFORM=bogus is set" in proc.stderr
    assert "Traceback" not in proc.stderr and not out.exists()
    proc = _run("import hsi.render.renderer as r, hsi.render.backend as rb\n"
                "rb.BACKENDS = ('nope1', 'nope2')\n"
                "try:\n    r.select_backend()\nexcept r.RenderBackendError as e:\n"
                "    print(e)\n", env)
    assert "nope1: " in proc.stdout and "nope2: " in proc.stdout, proc.stdout + proc.stderr
    assert RenderBackendError.__mro__[1] is RuntimeError


def test_osmesa_backend_fast_path(tmp_path: Path, floor_scene: Scene) -> None:
    """OSMesa renders single-sampled RGB (no alpha): the fast path has its own branch there."""
    env = dict(os.environ, PYOPENGL_PLATFORM="osmesa")
    scene = floor_scene.save(tmp_path / "floor")
    proc = _run("import numpy as np, hsi.render.renderer as r\n"
                "from hsi.scoring.body_proxy import tpose_joints\n"
                "j = tpose_joints()[None].repeat(2, 0) + [0.5, 0.0, 0.0]\n"
                "cfg = r.render_config(['width=96', 'height=64'])\n"
                f"a, b = (np.stack(list(r.render_frames(j, '{scene}', 'threequarter', "
                "cfg, fast=f))).astype(int) for f in (True, False))\n"
                "print(r.select_backend().name, np.abs(a - b).mean(), (a != b).any(-1).mean())\n",
                env)
    if "no working OpenGL backend" in proc.stderr:
        pytest.skip("OSMesa is not available here")
    name, mean, frac = proc.stdout.split()
    assert name == "osmesa" and float(mean) < 0.5 and float(frac) < 0.005, proc.stderr
