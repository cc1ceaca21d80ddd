"""Scoring on hand-computed cases: exact figures for a body clear of everything, a body sunk into
a box, a target at a known gap, feet below the floor, sliding feet; plugins and `hsi score`."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from hsi import plugins
from hsi.cli import main as hsi_main
from hsi.scoring import body_proxy as body
from hsi.scoring import scorer as scoring
from msq.motion import Motion
from msq.skeleton import JOINT_INDEX
from scenes.scene import Scene

TPOSE = body.tpose_joints()
PELVIS = TPOSE[JOINT_INDEX["pelvis"]]


def _frames(*offsets) -> np.ndarray:
    """The T-pose moved by each offset (3,): joints `(len(offsets), 22, 3)`."""
    return np.stack([TPOSE + np.asarray(o, float) for o in offsets])


def _box_surface(lo, hi, h=0.05) -> np.ndarray:
    """Grid points on the six faces of the box [lo, hi]."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    axes = [np.arange(lo[i], hi[i] + 1e-9, h) for i in range(3)]
    g = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    on = np.isclose(g, lo).any(1) | np.isclose(g, hi).any(1)
    return g[on]


def test_clear_of_everything():
    far_box = _box_surface([2.5, -0.5, 0.0], [3.5, 0.5, 1.0])
    joints = _frames([0, 0, 0], [0, 0.2, 0], [0, 0.4, 0])
    for name in ("proxy", "humanise"):
        fig = plugins.get("scorer", name)(joints, far_box)
        assert fig["non_collision"] == 1.0 and fig["contact"] == 0.0
        assert np.isnan(fig["goal_distance"])
        assert fig["floor_penetration_max"] == 0.0
        assert fig["foot_skating"] == pytest.approx(0.2 * 30)  # 0.2 m per frame at 30 fps


def test_goal_distance_is_the_gap_minus_the_radius():
    """A target point 0.5 m in front of the pelvis: the lower-back capsule (r = 0.12 m) is the
    nearest skin, so the goal distance is 0.38 m; 1 m farther in the other frame."""
    target = PELVIS + [0.0, 0.5, 0.0]
    pts = np.vstack([_box_surface([2.5, -0.5, 0.0], [3.5, 0.5, 1.0]), target])
    mask = np.zeros(len(pts), bool)
    mask[-1] = True
    joints = _frames([0, 0, 0], [0, -1.0, 0])          # walks away from the target
    fig = scoring.score(joints, pts, mask, "stand up from the chair")  # anchor: first frame
    assert fig["goal_distance"] == pytest.approx(0.5 - 0.12, abs=1e-12)
    fig = scoring.score(joints, pts, mask, "walk to the chair")        # anchor: last frame
    assert fig["goal_distance"] == pytest.approx(1.5 - 0.12, abs=1e-12)
    # touching: the target point inside the body gives 0
    touch = scoring.score(_frames([0, 0.45, 0]), pts, mask, "sit")
    assert touch["goal_distance"] == 0.0


def test_body_sunk_into_a_box():
    """Standing in a box whose top face is at z = 0.25 m: there the body is exactly the two
    vertical shanks, disks of radius 0.055 m round the ankles' xy. On a 2 mm grid aligned with
    the disk centres a grid point (a, b) steps from a centre is inside when a^2 + b^2 < 27.5^2
    (never equal: 756.25 is not an integer), so the fraction inside is known exactly."""
    joints = TPOSE.copy()
    for knee, ankle in (("l_knee", "l_ankle"), ("r_knee", "r_ankle")):
        joints[JOINT_INDEX[ankle], :2] = joints[JOINT_INDEX[knee], :2]  # vertical shanks
    h, half = 0.002, 150
    i = np.arange(-half, half + 1) * h
    top = np.stack(np.meshgrid(i, i, indexing="ij"), -1).reshape(-1, 2)
    pts = np.column_stack([top, np.full(len(top), 0.25)])
    a = np.arange(-28, 29)
    per_disk = int((a[:, None] ** 2 + a[None] ** 2 < 756.25).sum())
    assert per_disk == 2377
    fig = scoring.score(np.stack([joints, joints]), pts)
    assert fig["contact"] == 1.0
    assert fig["non_collision"] == pytest.approx(1 - 2 * per_disk / len(pts), abs=1e-12)
    # the dense signed distance agrees point by point
    sd = body.signed_distance(joints[None], pts)[0]
    assert (sd > 0).sum() == 2 * per_disk


def test_contact_threshold():
    """One point 4 cm above the skull: contact within 0.05 m, not for HUMANISE's 0."""
    point = TPOSE[JOINT_INDEX["head"]] + [0, 0, 0.10 + 0.04]
    pts = np.vstack([point, [5, 5, 5]])
    joints = _frames([0, 0, 0])
    assert plugins.get("scorer", "proxy")(joints, pts)["contact"] == 1.0
    assert plugins.get("scorer", "humanise")(joints, pts)["contact"] == 0.0
    assert scoring.score(joints, pts, config=scoring.ScoreConfig(contact_threshold=0.039))[
        "contact"] == 0.0


def test_standing_on_the_floor_is_clean():
    """The lowest foot joint on z = 0 (the project's convention): no penetration, and the floor
    is touched but not entered (the foot capsules sit on the joint line)."""
    g = np.arange(-1.0, 1.0001, 0.01)
    floor = np.column_stack([np.stack(np.meshgrid(g, g), -1).reshape(-1, 2),
                             np.zeros(len(g) ** 2)])
    fig = scoring.score(_frames([0, 0, 0]), floor)
    assert fig["non_collision"] == 1.0 and fig["contact"] == 1.0
    assert fig["floor_penetration_max"] == 0.0


def test_floor_penetration():
    pts = np.array([[5.0, 5.0, 5.0]])
    fig = scoring.score(_frames([0, 0, -0.03], [0, 0, 0]), pts)
    # the toe joints are the lowest: 0.03 m deep in frame 0, on the floor in frame 1
    assert fig["floor_penetration_max"] == pytest.approx(0.03, abs=1e-12)
    assert fig["floor_penetration_mean"] == pytest.approx(0.015, abs=1e-12)
    soles = scoring.ScoreConfig(sole_offset=0.045)
    fig = scoring.score(_frames([0, 0, -0.03]), pts, config=soles)
    assert fig["floor_penetration_max"] == pytest.approx(0.075, abs=1e-12)


def test_floor_penetration_on_a_raised_support():
    """Feet 3 cm into a 0.2 m platform, under a table top at 0.7 m (too high to carry them)."""
    mesh = trimesh.util.concatenate([
        trimesh.creation.box((4, 4, 0.02), trimesh.transformations.translation_matrix(
            (0, 0, -0.01))),
        trimesh.creation.box((1, 1, 0.2), trimesh.transformations.translation_matrix(
            (0, 0, 0.1))),
        trimesh.creation.box((1.5, 1.5, 0.05), trimesh.transformations.translation_matrix(
            (0, 0, 0.725))),
    ])
    scene = Scene(mesh, [("platform", np.arange(12, 24)), ("table", np.arange(24, 36))])
    pts = np.array([[5.0, 5.0, 5.0]])
    fig = scoring.score(_frames([0, 0, 0.17]), pts, scene=scene)
    assert fig["floor_penetration_max"] == pytest.approx(0.03, abs=1e-6)
    # beside the platform, on the floor: nothing
    fig = scoring.score(_frames([1.2, 0, 0.0]), pts, scene=scene.query)
    assert fig["floor_penetration_max"] == pytest.approx(0.0, abs=1e-6)


def test_feet_hanging_under_a_seat_do_not_penetrate():
    """A body sits high (CMU 74_12 style): its toes hang 0.25 m below the seat's underside,
    0.45 m above the floor. The seat above them is no support, so there is no penetration."""
    mesh = trimesh.util.concatenate([
        trimesh.creation.box((4, 4, 0.02), trimesh.transformations.translation_matrix(
            (0, 0, -0.01))),
        trimesh.creation.box((1, 1, 0.05), trimesh.transformations.translation_matrix(
            (0, 0, 0.725))),
    ])
    scene = Scene(mesh, [("seat", np.arange(12, 24))])
    old = scoring.ScoreConfig(support_search=0.3)  # the seat would count as the feet's support
    assert scoring.score(_frames([0, 0, 0.45]), np.array([[5.0, 5.0, 5.0]]), scene=scene,
                         config=old)["floor_penetration_max"] > 0.1
    fig = scoring.score(_frames([0, 0, 0.45]), np.array([[5.0, 5.0, 5.0]]), scene=scene)
    assert fig["floor_penetration_max"] == 0.0


def test_foot_skating():
    """The whole body slides along x at 0.5 m/s with its toes on the floor (the ankles, 6 cm
    up, are not planted): the planted feet move at exactly 0.5 m/s."""
    t = np.arange(31) / 30.0
    slide = _frames(*[(0.5 * s, 0, 0) for s in t])
    pts = np.array([[5.0, 5.0, 5.0]])
    assert scoring.score(slide, pts, fps=30)["foot_skating"] == pytest.approx(0.5, abs=1e-9)
    motion = Motion(joints=slide, fps=30.0)           # float32 joints, fps from the Motion
    assert scoring.score(motion, pts)["foot_skating"] == pytest.approx(0.5, abs=1e-5)
    still = _frames(*[(0, 0, 0)] * 5)
    assert scoring.score(still, pts)["foot_skating"] == 0.0
    flying = slide + [0, 0, 0.3]                       # nothing planted
    assert scoring.score(flying, pts)["foot_skating"] == 0.0


def test_anchor_frame_and_inputs():
    assert scoring.anchor_frame("stand up", 10) == 0
    assert scoring.anchor_frame("The person stands up from the sofa.", 10) == 0
    assert scoring.anchor_frame("stand_up", 10) == 0
    assert scoring.anchor_frame("getting up", 10) == 0
    assert scoring.anchor_frame("sit on the chair", 10) == 9
    assert scoring.anchor_frame("", 10) == 9
    joints = _frames([0, 0, 0])
    with pytest.raises(ValueError, match="target_mask"):
        scoring.score(joints, np.zeros((3, 3)), np.array([1, 0, 1]))
    with pytest.raises(ValueError, match="no points"):
        scoring.score(joints, np.zeros((3, 3)), np.zeros(3, bool))
    with pytest.raises(ValueError, match=r"joints: expected shape"):
        scoring.score(joints[0], np.zeros((3, 3)))
    with pytest.raises(ValueError, match="contact_threshold"):
        scoring.ScoreConfig(contact_threshold=-0.1)
    assert set(plugins.available("scorer")) >= {"proxy", "humanise"}


def _write_inputs(tmp_path):
    parts = [trimesh.creation.box((4, 4, 0.02)), trimesh.creation.box((0.6, 0.4, 0.9)),
             trimesh.creation.box((0.5, 0.5, 0.45)), trimesh.creation.box((0.5, 0.5, 0.45))]
    for part, centre in zip(parts, [(0, 0, -0.01), (0, 1.0, 0.45), (1.2, 0, 0.225),
                                    (-1.2, 0, 0.225)], strict=True):
        part.apply_translation(centre)
    scene = Scene(trimesh.util.concatenate(parts),
                  [("floor", np.arange(0, 12)), ("cabinet", np.arange(12, 24)),
                   ("chair", np.arange(24, 36)), ("chair", np.arange(36, 48))], name="test room")
    scene_path = scene.save(tmp_path / "room")
    # stands facing +y, the pelvis 0.5 m from the cabinet's front (y = 0.8)
    motion = Motion(joints=_frames(*[(0, 0.3 - 0.02 * k, 0) for k in range(10)])[::-1],
                    fps=30.0, text="walk to the cabinet")
    motion_path = motion.save(tmp_path / "walk.npz")
    return scene_path, motion_path


def test_hsi_score_command(tmp_path, capsys):
    scene_path, motion_path = _write_inputs(tmp_path)
    out = tmp_path / "figures.json"
    rc = hsi_main(["score", f"motion={motion_path}", f"scene={scene_path}", "target=cabinet",
                   f"json={out}"])
    printed = capsys.readouterr().out
    assert rc == 0, printed
    assert "goal_distance" in printed and "anchor frame 9" in printed
    figures = json.loads(out.read_text())["figures"]
    assert set(figures) == set(scoring.FIGURES)
    # the front of the cabinet is 0.5 m from the pelvis; the toes reach 0.155 m forward
    assert 0.2 < figures["goal_distance"] < 0.38
    assert figures["non_collision"] == 1.0 and figures["floor_penetration_max"] < 1e-6
    assert figures["contact"] == 1.0  # floor points within 0.05 m of the soles
    # by instance id, with the HUMANISE scorer: nothing is inside the body, so no contact,
    # unless the threshold is set explicitly
    for extra, contact in (([], 0.0), (["contact_threshold=0.05"], 1.0)):
        assert hsi_main(["score", f"motion={motion_path}", f"scene={scene_path}", "target=1",
                         "scorer=humanise", f"json={out}", *extra]) == 0
        assert json.loads(out.read_text())["figures"]["contact"] == contact
    # the built-in demo room; a free-text action with spaces
    assert hsi_main(["score", f"motion={motion_path}", "scene=demo:living_room", "target=sofa",
                     "action=stand up from the sofa", "num_points=4096"]) == 0
    assert "anchor frame 0" in capsys.readouterr().out


def test_hsi_score_errors(tmp_path, capsys):
    scene_path, motion_path = _write_inputs(tmp_path)
    base = ["score", f"motion={motion_path}", f"scene={scene_path}"]
    assert hsi_main(base + ["target=chair"]) == 1
    assert "ambiguous" in capsys.readouterr().err
    assert hsi_main(base + ["target=piano"]) == 1
    assert "labels: cabinet, chair, floor" in capsys.readouterr().err
    assert hsi_main(base + ["target=7"]) == 1
    assert hsi_main(base + ["support_search=-1"]) == 1
    assert "support_search must be" in capsys.readouterr().err
    assert hsi_main(["score", f"motion={tmp_path / 'none.npz'}", f"scene={scene_path}"]) == 1
    assert "not found" in capsys.readouterr().err
    assert hsi_main(base + ["scorer=nope"]) == 1
    assert "unknown scorer plugin 'nope'; available: humanise, proxy" in capsys.readouterr().err
    assert hsi_main(["score", f"scene={scene_path}"]) == 1
    assert "needs motion=" in capsys.readouterr().err
