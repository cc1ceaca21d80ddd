"""hsi.export: every exporter's file loads back (NPZ, BVH, GLB, JSON), the animated GLB body is
the scoring proxy at every frame, and `export` is atomic and plugin-driven."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from hsi import export as ex
from hsi import plugins
from hsi.export import (
    accessor_array,
    export,
    motion_to_glb,
    parse_glb,
    read_export_npz,
    scene_joints,
)
from hsi.scoring import body_proxy as body
from msq.axes import zup_to_yup
from msq.io import load_bvh
from msq.motion import Motion
from scenes.scene import Scene

CMU_WALK = Path(__file__).resolve().parents[2].parent / "shared/data/cmu/131_01.bvh"
_START, _END = body.segments(body.tpose_joints()[None])
# one sphere node per distinct capsule end point (joints, hand tips, the raised feet's ends) and
# one cylinder node per capsule of non-zero length (all but the head sphere)
N_POINTS = len(np.unique(np.concatenate([_START[0], _END[0]]).round(9), axis=0))
N_BONES = int((np.linalg.norm(_END[0] - _START[0], axis=1) > 0).sum())


@pytest.fixture(scope="module")
def motion() -> Motion:
    """Two seconds of a real CMU walk at 30 fps when ../shared/data is there, else a generated
    walk (T-pose moving forward with swinging legs and arms)."""
    if CMU_WALK.is_file():
        take = load_bvh(CMU_WALK).resample(30.0).slice(120, 180)
        return take.copy(text="a person walks forward", meta={"source": "cmu 131_01"})
    t = np.arange(60) / 30.0
    joints = np.repeat(body.tpose_joints()[None], len(t), axis=0)
    swing = 0.4 * np.sin(2 * np.pi * t)  # radians; limbs turn rigidly about hip / shoulder
    for pivot, chain, sign in ((1, [4, 7, 10], 1), (2, [5, 8, 11], -1),
                               (16, [18, 20], -1), (17, [19, 21], 1)):
        rot = Rotation.from_euler("x", sign * swing[:, None]).as_matrix()  # (T, 3, 3)
        rel = joints[:, chain] - joints[:, [pivot]]
        joints[:, chain] = joints[:, [pivot]] + np.einsum("tij,tkj->tki", rot, rel)
    joints[:, :, 1] += 1.2 * t[:, None]
    return Motion(joints, 30.0, "a person walks forward", {"source": "generated"})


@pytest.fixture(scope="module")
def scene() -> Scene:
    """A floor slab and a chair-sized box (two instances)."""
    floor = trimesh.creation.box([4.0, 4.0, 0.02])
    floor.apply_translation([0, 0, -0.01])
    chair = trimesh.creation.box([0.5, 0.5, 0.45])
    chair.apply_translation([1.0, 1.5, 0.225])
    mesh = trimesh.util.concatenate([floor, chair])
    nf = len(floor.faces)
    return Scene(mesh, [("floor", np.arange(nf)), ("chair", np.arange(nf, len(mesh.faces)))],
                 name="test_room")


TRANSFORM = np.eye(4)
TRANSFORM[:3, :3] = Rotation.from_euler("z", 30, degrees=True).as_matrix()
TRANSFORM[:3, 3] = [0.5, -1.0, 0.0]


def test_npz_loads_as_a_motion_with_scene_id_and_transform(tmp_path, motion, scene):
    out = export(motion, scene, tmp_path, formats=["npz"], transform=TRANSFORM)
    assert out == {"npz": tmp_path / "motion.npz"}
    back = Motion.load(out["npz"])  # Motion.load ignores the extra keys
    np.testing.assert_array_equal(back.joints, motion.joints)
    assert (back.fps, back.text, back.meta) == (motion.fps, motion.text, motion.meta)
    again, scene_id, transform = read_export_npz(out["npz"])
    assert scene_id == "test_room"
    np.testing.assert_array_equal(transform, TRANSFORM)
    with np.load(out["npz"], allow_pickle=False) as data:  # no pickled objects inside
        assert sorted(data.files) == ["fps", "joints", "meta", "scene_id", "text", "transform"]
    plain = motion.save(tmp_path / "plain.npz")
    assert read_export_npz(plain)[1:] == ("", pytest.approx(np.eye(4)))


def test_bvh_loads_back_within_a_centimetre_in_the_scene_frame(tmp_path, motion):
    out = export(motion, None, tmp_path, formats=["bvh"], transform=TRANSFORM)
    back = load_bvh(out["bvh"])
    expected = scene_joints(motion, TRANSFORM)
    assert back.num_frames == motion.num_frames and back.fps == pytest.approx(motion.fps)
    err = np.linalg.norm(back.joints - expected, axis=-1)
    # save_bvh fits one rest pose to the take; where the take's pelvis / spine3 children do
    # not keep that rest geometry exactly, the joint positions move by up to about a centimetre
    # (measured on CMU 131_01: mean 3.6 mm, max 10.1 mm, at a foot)
    assert err.mean() < 0.005 and err.max() < 0.02, f"max {err.max() * 100:.2f} cm"
    # a motion that the BVH skeleton represents exactly (e.g. one that came from a BVH) comes
    # back exactly, transform included
    exact = back.copy(joints=np.linalg.solve(TRANSFORM, np.c_[back.joints.reshape(-1, 3),
                                                              np.ones(back.joints.size // 3)].T)
                      .T[:, :3].reshape(back.joints.shape).astype(np.float32))
    again = load_bvh(export(exact, None, tmp_path / "exact", formats=["bvh"],
                            transform=TRANSFORM)["bvh"])
    err = np.linalg.norm(again.joints - back.joints, axis=-1)
    assert err.max() < 0.001, f"max {err.max() * 100:.2f} cm"


def test_json_round_trip(tmp_path, motion):
    scores = {"goal_distance": np.float32(0.125), "contact": 0.9, "non_collision": 1,
              "per_frame": np.array([0.5, 0.25]), "flags": {"ok": True, "bad": float("nan")}}
    out = export(motion, None, tmp_path, formats=["json"], scores=scores)
    text = out["json"].read_text()
    assert json.loads(text) == {"contact": 0.9, "flags": {"bad": None, "ok": True},
                                "goal_distance": 0.125, "non_collision": 1.0,
                                "per_frame": [0.5, 0.25]}
    assert text.index('"contact"') < text.index('"goal_distance"')  # keys sorted
    with pytest.raises(TypeError, match=r"scores\.obj: cannot write a object"):
        export(motion, None, tmp_path / "x", formats=["json"], scores={"obj": object()})
    assert not (tmp_path / "x").exists() or os.listdir(tmp_path / "x") == []


def node_matrix(node: dict, t_r_s: tuple | None = None) -> np.ndarray:
    """4x4 of a node's TRS (or of the given (translation, rotation xyzw, scale))."""
    t, r, s = t_r_s or (node.get("translation", [0, 0, 0]), node.get("rotation", [0, 0, 0, 1]),
                        node.get("scale", [1, 1, 1]))
    m = np.eye(4)
    m[:3, :3] = Rotation.from_quat(r).as_matrix() * np.asarray(s)
    m[:3, 3] = t
    return m


def body_at(doc: dict, binary: bytes, frame: int) -> np.ndarray:
    """World vertices (z-up, the root's rotation left out) of the animated body at `frame`,
    evaluated from the animation channels of the GLB."""
    root = next(n for n in doc["nodes"] if n.get("name") == "body")
    channels: dict[int, dict[str, np.ndarray]] = {}
    anim = doc["animations"][0]
    for ch in anim["channels"]:
        sampler = anim["samplers"][ch["sampler"]]
        values = accessor_array(doc, binary, sampler["output"])
        channels.setdefault(ch["target"]["node"], {})[ch["target"]["path"]] = values[frame]
    verts = []
    for child in root["children"]:
        node, trs = doc["nodes"][child], channels[child]
        local = node_matrix(node, (trs["translation"], trs.get("rotation", [0, 0, 0, 1]),
                                   trs.get("scale", [1, 1, 1])))
        prim = doc["meshes"][node["mesh"]]["primitives"][0]
        v = accessor_array(doc, binary, prim["attributes"]["POSITION"]).astype(np.float64)
        verts.append(v @ local[:3, :3].T + local[:3, 3])
    return np.concatenate(verts)


def test_glb_structure_scene_and_animation(tmp_path, motion, scene):
    out = export(motion, scene, tmp_path, formats=["glb"], transform=TRANSFORM)
    data = out["glb"].read_bytes()
    doc, binary = parse_glb(data)
    # every accessor lies inside its view and every view inside the buffer
    arrays = [accessor_array(doc, binary, i) for i in range(len(doc["accessors"]))]
    for acc, arr in zip(doc["accessors"], arrays, strict=True):
        assert len(arr) == acc["count"]
        if "min" in acc:
            np.testing.assert_allclose(np.atleast_2d(arr.T).T.min(0), acc["min"], rtol=1e-6)
    for mesh in doc["meshes"]:
        prim = mesh["primitives"][0]
        n_verts = doc["accessors"][prim["attributes"]["POSITION"]]["count"]
        assert arrays[prim["indices"]].max() < n_verts
        if "NORMAL" in prim["attributes"]:
            np.testing.assert_allclose(np.linalg.norm(arrays[prim["attributes"]["NORMAL"]],
                                                      axis=1), 1.0, atol=1e-5)
    anim = doc["animations"][0]
    assert len(anim["channels"]) == N_POINTS + 3 * N_BONES
    for sampler in anim["samplers"]:
        assert doc["accessors"][sampler["input"]]["count"] == motion.num_frames
        assert doc["accessors"][sampler["output"]]["count"] == motion.num_frames
        assert "min" in doc["accessors"][sampler["input"]]  # required by the spec
    times = arrays[anim["samplers"][0]["input"]]
    np.testing.assert_allclose(times, np.arange(motion.num_frames) / motion.fps, atol=1e-6)
    for sampler in anim["samplers"]:
        values = arrays[sampler["output"]]
        if values.shape[1] == 4:
            np.testing.assert_allclose(np.linalg.norm(values, axis=1), 1.0, atol=1e-5)
    # each joint node follows its joint in the scene frame
    expected = scene_joints(motion, TRANSFORM)
    names = {n["name"]: i for i, n in enumerate(doc["nodes"])}
    for ch in anim["channels"]:
        node_name = doc["nodes"][ch["target"]["node"]]["name"]
        if node_name == "body.l_wrist":
            got = arrays[anim["samplers"][ch["sampler"]]["output"]]
            np.testing.assert_allclose(got, expected[:, 20], atol=1e-5)
    assert {"floor.000", "chair.000", "body", "body.pelvis", "body.bone.l_thigh"} <= set(names)

    # trimesh reads it: scene nodes + body nodes, shared meshes, frame 0 in glTF's y-up frame
    loaded = trimesh.load(out["glb"], force="scene")
    assert len(loaded.graph.nodes_geometry) == 2 + N_POINTS + N_BONES
    assert len(loaded.geometry) == len(doc["meshes"])
    transform, geom = loaded.graph["body.pelvis"]
    centre = trimesh.transform_points(loaded.geometry[geom].vertices, transform).mean(0)
    np.testing.assert_allclose(centre, zup_to_yup(expected[0, 0]), atol=1e-3)
    floor_t, floor_g = loaded.graph["floor.000"]
    floor = trimesh.transform_points(loaded.geometry[floor_g].vertices, floor_t)
    assert floor[:, 1].max() == pytest.approx(0.0, abs=1e-6)  # the floor is y = 0 in glTF


def test_glb_body_is_the_scoring_proxy_at_every_frame(motion):
    doc, binary = parse_glb(motion_to_glb(motion, None, transform=TRANSFORM))
    joints = scene_joints(motion, TRANSFORM)
    for frame in (0, motion.num_frames // 2, motion.num_frames - 1):
        verts = body_at(doc, binary, frame)
        # no vertex lies outside the capsules (signed distance is positive inside)
        sd = body.signed_distance(joints[frame:frame + 1], verts)[0]
        assert sd.min() > -1e-4
        # and the proxy's whole surface is covered: within polygon sag of the GLB geometry
        surface, _ = body.surface_points(joints[frame:frame + 1], 1500, seed=frame)
        mesh = glb_body_mesh(doc, binary, frame)
        _, dist, _ = trimesh.proximity.closest_point(mesh, surface[0])
        assert dist.max() < 0.004, f"frame {frame}: proxy surface {dist.max():.4f} m from GLB"


def glb_body_mesh(doc: dict, binary: bytes, frame: int) -> trimesh.Trimesh:
    """The animated body at `frame` as one mesh (z-up scene frame)."""
    verts = body_at(doc, binary, frame)
    root = next(n for n in doc["nodes"] if n.get("name") == "body")
    faces, offset = [], 0
    for child in root["children"]:
        prim = doc["meshes"][doc["nodes"][child]["mesh"]]["primitives"][0]
        faces.append(accessor_array(doc, binary, prim["indices"]).reshape(-1, 3) + offset)
        offset += doc["accessors"][prim["attributes"]["POSITION"]]["count"]
    return trimesh.Trimesh(verts, np.concatenate(faces), process=False)


def test_glb_frames_mode_and_body_only(tmp_path, motion, scene):
    out = export(motion, scene, tmp_path, formats=["glb"], options={"glb": {"mode": "frames",
                                                                            "every": 20}})
    doc, _ = parse_glb(out["glb"].read_bytes())
    assert "animations" not in doc
    frames = [n["name"] for n in doc["nodes"] if n["name"].startswith("body.frame_")]
    assert frames == ["body.frame_000000", "body.frame_000020", "body.frame_000040",
                      "body.frame_000059"]
    loaded = trimesh.load(out["glb"], force="scene")
    assert len(loaded.graph.nodes_geometry) == 2 + 4
    t, g = loaded.graph["body.frame_000020"]
    expected = body.body_mesh(motion.joints[20])
    got = trimesh.transform_points(loaded.geometry[g].vertices, t)
    np.testing.assert_allclose(got, zup_to_yup(expected.vertices), atol=1e-5)

    alone = trimesh.load(export(motion, None, tmp_path / "alone", formats=["glb"])["glb"],
                         force="scene")
    assert len(alone.graph.nodes_geometry) == N_POINTS + N_BONES
    with pytest.raises(ValueError, match="glb mode"):
        motion_to_glb(motion, mode="skinned")


def test_export_all_formats_and_plugins(tmp_path, motion, scene):
    out = export(motion, scene, tmp_path, scores={"contact": 1.0}, name="take")
    assert out == {"npz": tmp_path / "take.npz", "bvh": tmp_path / "take.bvh",
                   "glb": tmp_path / "take.glb", "json": tmp_path / "take.scores.json"}
    assert sorted(os.listdir(tmp_path)) == sorted(p.name for p in out.values())
    assert "json" not in export(motion, None, tmp_path / "noscores")  # no scores, no JSON
    for name in ("npz", "bvh", "glb", "json"):
        assert plugins.get("exporter", name) is getattr(ex, f"export_{name}")


def test_export_checks_before_writing_and_is_atomic(tmp_path, motion, monkeypatch):
    with pytest.raises(plugins.PluginError, match="unknown exporter plugin 'fbx'"):
        export(motion, None, tmp_path / "a", formats=["npz", "fbx"])
    with pytest.raises(ValueError, match="4x4 affine"):
        export(motion, None, tmp_path / "a", transform=np.ones((3, 3)))
    with pytest.raises(TypeError, match="out_dir"):
        export(motion)
    assert not (tmp_path / "a").exists()

    def broken(*args, **kwargs):
        raise RuntimeError("out of memory")

    monkeypatch.setattr(ex, "motion_to_glb", broken)
    with pytest.raises(RuntimeError, match="out of memory"):
        export(motion, None, tmp_path / "b", formats=["npz", "glb"])
    assert os.listdir(tmp_path / "b") == ["motion.npz"]  # complete files only, no temporaries


def test_third_party_exporter_gets_the_same_arguments(tmp_path, motion, monkeypatch):
    seen = {}

    def export_txt(motion, path, *, scene=None, scores=None, transform=None, **options):
        seen.update(options, scene=scene, transform=transform)
        Path(path).write_text(f"{motion.num_frames}\n")
        return path

    export_txt.suffix = ".frames.txt"
    monkeypatch.setitem(plugins.REGISTRY._items["exporter"], "txt", export_txt)
    out = export(motion, None, tmp_path, formats=["txt"], options={"txt": {"flag": 1}})
    assert out["txt"] == tmp_path / "motion.frames.txt"
    assert out["txt"].read_text() == f"{motion.num_frames}\n"
    assert seen["flag"] == 1 and seen["scene"] is None
