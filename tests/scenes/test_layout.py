"""Layout JSON: round trip, building a Scene (shell, placement, supports), and bad input."""

from __future__ import annotations

import copy
import json
import warnings

import numpy as np
import pytest
import trimesh

from scenes import models
from scenes.layout import Layout, LayoutError, build_scene, load_layout, read_layout
from scenes.mesh_io import MissingTextureWarning
from scenes.scene import Scene

LAYOUT = {
    "name": "test room",
    "room": {"width": 5.0, "depth": 4.0, "height": 2.6, "wall_thickness": 0.1,
             "door": {"wall": "south", "offset": -1.2, "width": 0.9, "height": 2.05}},
    "objects": [
        {"label": "sofa", "generator": "sofa", "params": {"width": 2.0}, "position": [0.5, -1.5]},
        {"label": "chair", "generator": "chair", "position": [1.0, 1.0], "yaw": 90,
         "scale": [1.0, 1.0, 1.1]},
        {"label": "table", "generator": "table", "position": [-1.0, 0.8], "yaw": 30.0},
    ],
}


def test_json_round_trip(tmp_path):
    layout = Layout.from_dict(LAYOUT)
    again = Layout.from_json(layout.to_json())
    assert again == layout
    path = layout.save(tmp_path / "room.json")
    assert read_layout(path) == layout
    assert json.loads(path.read_text())["objects"][1]["scale"] == [1.0, 1.0, 1.1]


def test_build_scene_shell_and_objects():
    scene = build_scene(Layout.from_dict(LAYOUT))
    assert [(i.id, i.label, i.nyu40) for i in scene.instances] == [
        (0, "floor", 2), (1, "wall", 1), (2, "sofa", 6), (3, "chair", 5), (4, "table", 7)]
    floor = scene.instance_mesh(0)
    assert np.all(floor.vertices[:, 2] == 0.0) and np.all(floor.face_normals[:, 2] > 0.99)
    lo, hi = scene.bounds
    np.testing.assert_allclose(lo, [-2.6, -2.1, 0.0])
    np.testing.assert_allclose(hi, [2.6, 2.1, 2.6])
    # the door: a horizontal ray through the gap passes at 1 m, meets the lintel at 2.3 m
    def meets_south_wall(x: float, z: float) -> bool:
        hits, _, _ = scene.mesh.ray.intersects_location([[x, -3.0, z]], [[0, 1.0, 0]])
        return bool(np.any((hits[:, 1] >= -2.1 - 1e-9) & (hits[:, 1] <= -2.0 + 1e-9)))

    assert not meets_south_wall(-1.2, 1.0) and meets_south_wall(-1.2, 2.3)
    assert meets_south_wall(-1.7, 1.0) and meets_south_wall(1.5, 1.0)  # beside the door


def test_placement_yaw_scale_and_supports():
    scene = build_scene(Layout.from_dict(LAYOUT))
    chair = scene.instance_mesh(3)
    np.testing.assert_allclose(chair.bounds.mean(0)[:2], [1.0, 1.0], atol=1e-6)
    assert chair.bounds[1, 2] == pytest.approx(0.86 * 1.1)
    back = chair.vertices[chair.vertices[:, 2] > 0.6]
    assert back[:, 0].mean() > 1.15  # yaw 90: the front faces -x, so the back is at +x
    rec = scene.meta["objects"]["3"]
    assert rec["front"] == pytest.approx([-1.0, 0.0])
    (seat,) = rec["supports"]
    assert seat["action"] == "sit" and seat["height"] == pytest.approx(0.45 * 1.1)
    assert seat["facing"] == pytest.approx([-1.0, 0.0])
    sofa = scene.meta["objects"]["2"]
    assert [s["action"] for s in sofa["supports"]] == ["sit", "lie"]
    assert sofa["footprint"]["extents"] == pytest.approx([2.0, 0.9])
    # supports lie on the mesh: a ray down through the sofa seat's centre hits at its height
    cx, cy, cz = sofa["supports"][0]["centre"]
    hits, _, _ = scene.mesh.ray.intersects_location([[cx, cy, 2.0]], [[0, 0, -1.0]])
    assert hits[:, 2].max() == pytest.approx(cz)
    table = scene.instance(4)
    assert table.obb.extents[:2] == pytest.approx([1.2, 0.8], abs=1e-6)
    assert np.degrees(table.obb.yaw) % 90 == pytest.approx(30.0, abs=1e-4)


def test_scene_save_load_keeps_meta(tmp_path):
    scene = build_scene(Layout.from_dict(LAYOUT))
    back = Scene.load(scene.save(tmp_path / "room"))
    assert back.meta == json.loads(json.dumps(scene.meta))
    assert Layout.from_dict(back.meta["layout"]) == Layout.from_dict(LAYOUT)
    # every instance comes back with its own faces (ids, labels, classes and face sets)
    assert [(i.id, i.label, i.nyu40) for i in back.instances] == \
        [(i.id, i.label, i.nyu40) for i in scene.instances]
    for a, b in zip(scene.instances, back.instances, strict=True):
        assert np.array_equal(a.faces, b.faces)
    assert np.array_equal(back.face_instance, scene.face_instance)


def test_file_objects_resolve_relative_to_the_json(tmp_path):
    box = trimesh.creation.box(extents=(0.4, 0.3, 0.5))
    box.apply_translation([5.0, 5.0, 5.0])  # any origin: loading recentres the footprint
    (tmp_path / "models").mkdir()
    box.export(tmp_path / "models" / "crate.ply")
    data = {"room": {"width": 4, "depth": 4},
            "objects": [{"label": "box", "file": "models/crate.ply", "position": [1, 1]}]}
    (tmp_path / "room.json").write_text(json.dumps(data))
    scene = load_layout(tmp_path / "room.json")
    inst = scene.instances_by_label("box")[0]
    np.testing.assert_allclose(inst.aabb, [[0.8, 0.85, 0.0], [1.2, 1.15, 0.5]], atol=1e-6)
    assert inst.nyu40 == 29 and scene.name == "room"


def test_model_objects():
    if "sofa_03" not in models.polyhaven_models():
        pytest.skip("../shared/data/furniture is absent: the Poly Haven models are needed here")
    data = {"room": {"width": 5, "depth": 4}, "objects": [
        {"label": "sofa", "model": "polyhaven:sofa_03", "position": [0, -1.5]}]}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MissingTextureWarning)
        scene = build_scene(Layout.from_dict(data))
    rec = scene.meta["objects"]["2"]
    assert rec["source"] == "model:polyhaven:sofa_03" and rec["kind"] == "sofa"
    assert 0.4 < rec["supports"][0]["height"] < 0.62
    assert scene.instance(2).nyu40 == 6


def _bad(path: str, value):
    data = copy.deepcopy(LAYOUT)
    *keys, last = path.split("/")
    node = data
    for k in keys:
        node = node[int(k)] if isinstance(node, list) else node[k]
    if value is KeyError:
        del node[last]
    else:
        node[last] = value
    return data


@pytest.mark.parametrize("data, message", [
    (_bad("room", KeyError), r"\(top level\): missing \['room'\]"),
    (_bad("room/width", -1), r"room.width: must be positive"),
    (_bad("room/depth", "4"), r"room.depth: expected a finite number"),
    (_bad("room/door/wall", "up"), r"room.door.wall: 'up' is not one of"),
    (_bad("room/door/width", 6.0), r"room.door: a 6.0 m door .* does not fit"),
    (_bad("objects/1/position", [1.0]), r"objects\[1\].position: expected \[x, y\]"),
    (_bad("objects/0/position", [0.0, float("nan")]), r"objects\[0\].position\[1\]"),
    (_bad("objects/2/yaw", "north"), r"objects\[2\].yaw: expected a finite number"),
    (_bad("objects/0/model", "polyhaven:sofa_03"), r"objects\[0\]: needs exactly one of"),
    (_bad("objects/1/generator", "throne"), r"objects\[1\].generator/params: .*'throne'"),
    (_bad("objects/0/params", {"legs": 4}), r"objects\[0\].generator/params: .*\['legs'\]"),
    (_bad("objects/0/colour", "red"), r"objects\[0\]: unknown fields \['colour'\]"),
    (_bad("objects/1/scale", [1, 2]), r"objects\[1\].scale: expected a number or"),
    (_bad("objects/1/scale", 0), r"objects\[1\].scale: must be positive"),
    (_bad("objects/2/label", ""), r"objects\[2\].label: expected a non-empty string"),
    (_bad("objects/2/nyu40", 77), r"objects\[2\].nyu40: expected an integer 0..40"),
    (_bad("objects", {"a": 1}), r"objects: expected a list"),
])
def test_bad_layouts_name_the_field(data, message):
    with pytest.raises(LayoutError, match=message):
        Layout.from_dict(data)


def test_bad_files():
    with pytest.raises(LayoutError, match="not valid JSON"):
        Layout.from_json("{room: 1")
    with pytest.raises(FileNotFoundError, match="layout file not found"):
        load_layout("/nonexistent/room.json")
    data = {"room": {"width": 4, "depth": 4},
            "objects": [{"label": "lamp", "file": "/nonexistent/lamp.glb", "position": [0, 0]}]}
    with pytest.raises(FileNotFoundError, match=r"objects\[0\] \(lamp\).*lamp.glb"):
        build_scene(Layout.from_dict(data))
