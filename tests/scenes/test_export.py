"""GLB and ScanNet export of scenes, read back with trimesh and the project's own readers."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from scenes.demo import demo_scene
from scenes.export import export_glb, export_scannet, glb_nodes
from scenes.loaders import load_scene
from scenes.procedural import generate_scene


@pytest.fixture(scope="module")
def room():
    return demo_scene("demo:living_room")


def test_glb_one_node_per_instance_with_colours(room, tmp_path):
    path = export_glb(room, tmp_path / "room.glb")
    assert path.read_bytes()[:4] == b"glTF"
    back = trimesh.load(path, process=False)
    assert isinstance(back, trimesh.Scene)
    nodes = glb_nodes(room)
    assert len(nodes) == len(room.instances) == len(back.geometry) == 14
    assert sorted(back.graph.nodes_geometry) == sorted(n for n, _, _ in nodes)
    colours = room.vertex_colors
    for name, extras, faces in nodes:
        geom = back.geometry[back.graph[name][1]]
        verts = np.unique(room.mesh.faces[faces])
        assert len(geom.vertices) == len(verts) and len(geom.faces) == len(faces)
        assert geom.metadata["instance_id"] == extras["instance_id"]
        assert geom.metadata["nyu40"] == room.instance(extras["instance_id"]).nyu40
        assert geom.visual.kind == "vertex"
        # submesh keeps vertex order, so colours match one to one
        np.testing.assert_array_equal(np.asarray(geom.visual.vertex_colors)[:, :3],
                                      colours[verts])
    assert {n for n, _, _ in nodes} >= {"floor.000", "wall.000", "chair.000", "chair.003"}
    meta = back.metadata["msq_hsi"]
    assert meta["name"] == "demo:living_room" and meta["up"] == "y"


def test_glb_is_y_up(room, tmp_path):
    back = trimesh.load(export_glb(room, tmp_path / "room.glb"), process=False)
    assert back.bounds[1, 1] == pytest.approx(2.7, abs=1e-5)  # the wall height, along +y
    assert back.bounds[0, 1] == pytest.approx(0.0, abs=1e-6)
    flat = trimesh.load(export_glb(room, tmp_path / "flat.glb", y_up=False), process=False)
    np.testing.assert_allclose(flat.bounds, room.bounds, atol=1e-5)


def test_glb_round_trip_through_the_scene_loader(room, tmp_path):
    back = load_scene(export_glb(room, tmp_path / "room.glb"))
    assert len(back.instances) == len(room.instances)
    assert sorted(i.label for i in back.instances) == sorted(i.label for i in room.instances)
    assert sorted(i.nyu40 for i in back.instances) == sorted(i.nyu40 for i in room.instances)
    # same geometry in the same (z-up) frame: every instance box comes back
    boxes = sorted(np.round(i.aabb, 4).ravel().tolist() for i in room.instances)
    again = sorted(np.round(i.aabb, 4).ravel().tolist() for i in back.instances)
    np.testing.assert_allclose(again, boxes, atol=2e-4)


def test_glb_of_a_generated_room_with_duplicate_labels(tmp_path):
    scene = generate_scene(8)
    back = trimesh.load(export_glb(scene, tmp_path / "gen"), process=False)
    assert (tmp_path / "gen.glb").is_file()
    assert len(back.geometry) == len(scene.instances)
    assert sum(len(g.vertices) for g in back.geometry.values()) == len(scene.mesh.vertices)


def test_scannet_round_trip(room, tmp_path):
    from scenes.scannet import load_scannet

    paths = export_scannet(room, tmp_path / "scene0007_00", "scene0007_00")
    assert paths["mesh"].name == "scene0007_00_vh_clean_2.ply"
    header = paths["mesh"].read_bytes()[:400].decode("ascii", "replace")
    assert "format binary_little_endian 1.0" in header and "property uchar alpha" in header
    agg = json.loads(paths["aggregation"].read_text())
    assert [g["label"] for g in agg["segGroups"]] == [i.label for i in room.instances]
    back = load_scannet(tmp_path / "scene0007_00")
    assert [(i.label, i.nyu40, len(i.faces)) for i in back.instances] == \
        [(i.label, i.nyu40, len(i.faces)) for i in room.instances]
    np.testing.assert_allclose(back.meta["scannet"]["translation"], 0.0, atol=1e-9)  # floor at 0
    np.testing.assert_allclose(back.mesh.triangles, room.mesh.triangles, atol=1e-6)


def test_scannet_export_without_the_writer(monkeypatch, room, tmp_path):
    import sys

    monkeypatch.setitem(sys.modules, "scenes.scannet", None)  # as if the module were absent
    with pytest.raises(ImportError, match="needs scenes.scannet.write_scannet"):
        export_scannet(room, tmp_path)
