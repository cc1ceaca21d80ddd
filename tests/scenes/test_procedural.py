"""Procedural rooms and the demo rooms, checked on the built Scene (instance OBBs from the mesh,
not the generator's own bookkeeping): no overlaps, inside the room, reachable on foot, against
walls where natural, reproducible per seed."""

from __future__ import annotations

import hashlib
import itertools
import warnings

import numpy as np
import pytest
from omegaconf import OmegaConf

from msq_hsi.paths import config_dir
from scenes import models
from scenes.demo import demo_layout, demo_scene, list_demo_scenes
from scenes.layout import Layout, Room
from scenes.loaders import load_scene
from scenes.mesh_io import MissingTextureWarning
from scenes.placement import reachability
from scenes.procedural import (
    RoomConfig,
    SceneConfig,
    generate_room,
    generate_scene,
    room_config,
    scene_from_config,
)
from scenes.scene import OrientedBox, Scene

SEEDS = range(12)
WALL_KINDS = {"sofa", "bed", "bookshelf", "cabinet", "desk", "wardrobe", "toilet"}


def _polygon(box: OrientedBox) -> np.ndarray:
    """Footprint corners (4, 2), counter-clockwise."""
    return box.corners()[[0, 4, 6, 2], :2]


def _clip_area(a: np.ndarray, b: np.ndarray) -> float:
    """Area of the intersection of two convex counter-clockwise polygons (Sutherland-Hodgman)."""
    out = list(a)
    for p, q in zip(b, np.roll(b, -1, 0), strict=True):
        edge = q - p
        inside = [edge[0] * (v[1] - p[1]) - edge[1] * (v[0] - p[0]) >= 0 for v in out]
        new = []
        for k, v in enumerate(out):
            w, w_in = out[k - 1], inside[k - 1]
            if inside[k] != w_in:
                d = v - w
                t = (edge[0] * (w[1] - p[1]) - edge[1] * (w[0] - p[0])) / \
                    (edge[1] * d[0] - edge[0] * d[1])
                new.append(w + t * d)
            if inside[k]:
                new.append(v)
        out = new
        if not out:
            return 0.0
    xy = np.asarray(out)
    return float(abs(np.dot(xy[:, 0], np.roll(xy[:, 1], -1)) - np.dot(xy[:, 1],
                                                                     np.roll(xy[:, 0], -1))) / 2)


def _objects(scene: Scene) -> list:
    return [i for i in scene.instances if i.label not in ("floor", "wall")]


def check_scene(scene: Scene) -> None:
    room = Layout.from_dict(scene.meta["layout"]).room
    objs = _objects(scene)
    assert objs, "a room without furniture"
    for a, b in itertools.combinations(objs, 2):
        area = _clip_area(_polygon(a.obb), _polygon(b.obb))
        assert area == 0.0, f"{a} overlaps {b} by {area:.4f} m2"
    half = np.array([room.width, room.depth]) / 2
    for inst in objs:
        verts = scene.mesh.vertices[np.unique(scene.mesh.faces[inst.faces])]
        assert np.all(np.abs(verts[:, :2]) <= half + 1e-6), f"{inst} pokes out of the room"
        assert verts[:, 2].min() >= -1e-9 and verts[:, 2].max() <= room.height
        rec = scene.meta["objects"][str(inst.id)]
        assert rec["label"] == inst.label and rec["nyu40"] == inst.nyu40
    reach = reachability(room, [i.obb for i in objs])
    assert reach.all_reachable, [o for o, ok in zip(objs, reach.object_reachable, strict=True)
                                   if not ok]
    # the walkable floor reached from the door is a real share of the free floor
    assert reach.reachable.sum() >= 0.8 * reach.free.sum() - 40


@pytest.fixture(scope="module")
def rooms() -> dict[int, Scene]:
    return {seed: generate_scene(seed) for seed in SEEDS}


@pytest.mark.parametrize("seed", SEEDS)
def test_generated_rooms_are_valid(rooms, seed):
    scene = rooms[seed]
    check_scene(scene)
    room = scene.meta["room"]
    assert 3.5 <= room["width"] <= 7.0 and 3.5 <= room["depth"] <= 7.0


def test_every_room_type(rooms):
    for room_type in ("living_room", "bedroom", "office", "dining", "bathroom"):
        for seed in range(3):
            scene = generate_scene(seed, {"room_type": room_type})
            check_scene(scene)
            kinds = {r["kind"] for r in scene.meta["objects"].values()}
            assert {"living_room": "sofa", "bedroom": "bed", "office": "desk", "dining": "table",
                    "bathroom": "toilet"}[room_type] in kinds


def test_pieces_stand_against_walls_and_chairs_face_tables(rooms):
    for scene in rooms.values():
        room = Layout.from_dict(scene.meta["layout"]).room
        tables = [r for r in scene.meta["objects"].values() if r["kind"] in ("table", "desk")]
        for rec in scene.meta["objects"].values():
            centre, d = np.array(rec["footprint"]["centre"]), rec["footprint"]["extents"][1]
            front = np.array(rec["front"])
            if rec["kind"] in WALL_KINDS:
                back = centre - front * d / 2  # the middle of the back edge
                gap = (np.array([room.width, room.depth]) / 2 - np.abs(back)).min()
                assert gap == pytest.approx(0.02, abs=1e-3), rec
            if rec["kind"] == "chair" and tables:
                near = min(tables, key=lambda t: np.linalg.norm(np.array(t["position"]) - centre))
                to_table = np.array(near["position"]) - centre
                assert front @ to_table > 0, rec


def test_seeds_reproduce_and_differ(rooms):
    assert generate_room(3).to_json() == generate_room(3).to_json()
    a, b = generate_scene(3), rooms[3]
    np.testing.assert_array_equal(a.mesh.vertices, b.mesh.vertices)
    assert len({generate_room(s).to_json() for s in range(6)}) == 6
    assert generate_room(3, {"room_type": "office"}).to_json() != generate_room(3).to_json()


def test_supports_are_in_the_meta(rooms):
    found = set()
    for scene in rooms.values():
        for rec in scene.meta["objects"].values():
            for s in rec["supports"]:
                found.add((rec["kind"], s["action"]))
                assert 0.38 <= s["height"] <= 0.65 and len(s["corners"]) == 4
    assert {("chair", "sit"), ("sofa", "lie"), ("bed", "lie")} <= found


def test_real_models_when_present():
    if not models.polyhaven_models():
        pytest.skip("../shared/data/furniture is absent: the Poly Haven models are needed here")
    used = set()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MissingTextureWarning)
        for seed in range(4):
            scene = generate_scene(seed, {"real_models": 1.0, "room_type": "living_room"})
            check_scene(scene)
            used |= {r["source"] for r in scene.meta["objects"].values()}
    assert any(s.startswith("model:polyhaven:") for s in used)


# -- demo rooms -----------------------------------------------------------------------------------
def _digest(scene: Scene) -> str:
    h = hashlib.sha256()
    for array in (scene.mesh.vertices, scene.mesh.faces, scene.vertex_colors, scene.face_instance):
        h.update(np.ascontiguousarray(array).tobytes())
    return h.hexdigest()


# pinned: the demo room must be the same bytes on every machine; if you change the demo room or
# the furniture on purpose, update this digest (and say so in the change)
LIVING_ROOM_SHA256 = "be8280fac8d8e5565771c7abcd33a4c07722a9789c9a1386d4b937dd49b7e4f5"


@pytest.mark.parametrize("name", list_demo_scenes())
def test_demo_rooms_are_valid_and_deterministic(name):
    a, b = demo_scene(name), demo_scene(name)
    assert _digest(a) == _digest(b)
    check_scene(a)
    assert a.name == name and a.meta["source"] == "demo"
    assert all(r["source"].startswith("generator:") for r in a.meta["objects"].values())


def test_demo_living_room_contents_and_pinned_bytes():
    scene = demo_scene("demo:living_room")
    labels = {i.label for i in scene.instances}
    assert {"sofa", "table", "bookshelf"} <= labels and labels & {"armchair", "chair"}
    assert _digest(scene) == LIVING_ROOM_SHA256
    assert list_demo_scenes() == ["demo:living_room", "demo:bedroom", "demo:office"]
    assert {"bed", "nightstand", "wardrobe"} <= {i.label for i in demo_scene("demo:bedroom")
                                                 .instances}
    with pytest.raises(KeyError, match="unknown demo scene 'demo:kitchen'"):
        demo_scene("demo:kitchen")
    assert demo_layout("living_room").to_json() == demo_layout("demo:living_room").to_json()


def test_demo_through_the_scene_loader():
    assert _digest(load_scene("demo:living_room")) == _digest(demo_scene())


# -- configs --------------------------------------------------------------------------------------
def test_room_config_checks_keys():
    with pytest.raises(KeyError, match="unknown keys \\['rooms'\\]"):
        room_config({"rooms": 3})
    with pytest.raises(ValueError, match="unknown room type 'kitchen'"):
        room_config({"room_type": "kitchen"})
    with pytest.raises(ValueError, match="width must be \\[low, high\\]"):
        room_config({"width": [7.0, 3.5]})
    node = OmegaConf.create({"width": [4, 5], "counts": {"bedroom.nightstand": [2, 2]}})
    assert room_config(node).counts == {"bedroom.nightstand": [2, 2]}
    assert room_config({"width": [4, 4], "depth": [4, 4]}).width == [4, 4]
    layout = generate_room(0, {"width": [4.0, 4.0], "depth": [5.0, 5.0]})
    assert (layout.room.width, layout.room.depth) == (4.0, 5.0)


@pytest.mark.parametrize("name", ["procedural", "living_room", "bedroom", "office", "dining",
                                  "demo"])
def test_hydra_scene_group(name):
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(config_dir() / "scene"), version_base="1.3"):
        cfg = compose(config_name=name)
    typed = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(SceneConfig), cfg))
    assert isinstance(typed.generator, RoomConfig)
    scene = scene_from_config(typed)
    if name == "demo":
        assert scene.name == "demo:living_room"
    elif name != "procedural":
        assert scene.meta["layout"]["meta"]["room_type"] == name


def test_scene_from_config_sources(tmp_path):
    layout = demo_layout("demo:office")
    path = layout.save(tmp_path / "office.json")
    assert len(scene_from_config({"source": str(path)}).instances) == 2 + len(layout.objects)
    saved = demo_scene("demo:bedroom").save(tmp_path / "bedroom")
    assert scene_from_config({"source": str(saved)}).name == "demo:bedroom"
    with pytest.raises(ValueError, match="scene source 'room.obj'"):
        scene_from_config({"source": "room.obj"})


def test_reachability_finds_a_walled_in_object():
    room = Room(4.0, 4.0)
    boxes = [OrientedBox(np.array([0.0, 1.0, 0.5]), np.array([4.0, 0.3, 1.0]), 0.0),  # a barrier
             OrientedBox(np.array([0.0, 1.7, 0.5]), np.array([0.5, 0.5, 1.0]), 0.0)]  # behind it
    r = reachability(room, boxes, start=(0.0, -1.0))
    assert r.object_reachable.tolist() == [True, False]
    assert reachability(room, boxes[1:], start=(0.0, -1.0)).all_reachable


