"""ScanNet reader and writer: the real file layout, instances, labels, HUMANISE normalisation."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np
import pytest
import trimesh

from scenes.demo import demo_scene
from scenes.loaders import load_scene
from scenes.mesh_io import PointCloudError
from scenes.ply import read_ply
from scenes.scannet import (
    MissingSegmentsError,
    NoFloorError,
    is_scannet,
    load_scannet,
    write_scannet,
)
from scenes.scene import Scene, SceneError

# coordinates are multiples of 1/16 so float32 storage and the floor mean are exact
BOXES = [("floor", (4, 3, 0.125), (0.5, 1.25, -0.0625)),
         ("wall", (4, 0.125, 2.5), (0.5, -0.3125, 1.25)),
         ("chair", (0.5, 0.5, 0.875), (1.0, 1.0, 0.4375)),
         ("table", (1.25, 0.75, 0.75), (-0.5, 1.5, 0.375)),
         ("sofa", (2.0, 0.875, 0.75), (0.5, 2.25, 0.375))]


def box_scene() -> Scene:
    meshes = [trimesh.creation.box(extents=e, transform=trimesh.transformations
                                   .translation_matrix(c)) for _, e, c in BOXES]
    mesh = trimesh.util.concatenate(meshes)
    rgba = np.random.default_rng(0).integers(0, 256, (len(mesh.vertices), 4)).astype(np.uint8)
    mesh = trimesh.Trimesh(mesh.vertices, mesh.faces, vertex_colors=rgba, process=False)
    starts = np.cumsum([0] + [len(m.faces) for m in meshes])
    return Scene(mesh, [(label, np.arange(starts[k], starts[k + 1]))
                        for k, (label, _, _) in enumerate(BOXES)], name="boxes")


@pytest.fixture()
def written(tmp_path: Path) -> tuple[Scene, dict[str, Path]]:
    scene = box_scene()
    return scene, write_scannet(scene, tmp_path / "scene0042_00", "scene0042_00")


def test_round_trip_is_exact(written):
    scene, paths = written
    back = load_scannet(paths["mesh"].parent, normalize=False)
    assert back.name == "scene0042_00"
    np.testing.assert_array_equal(back.mesh.vertices, scene.mesh.vertices.astype(np.float32))
    np.testing.assert_array_equal(back.mesh.faces, scene.mesh.faces)
    np.testing.assert_array_equal(back.face_instance, scene.face_instance)
    np.testing.assert_array_equal(back.vertex_colors, scene.vertex_colors)
    assert [(i.id, i.label, i.nyu40) for i in back.instances] == \
        [(i.id, i.label, i.nyu40) for i in scene.instances]
    assert [i.nyu40_name for i in back.instances] == ["floor", "wall", "chair", "table", "sofa"]


def test_humanise_normalisation_numbers(written):
    scene, paths = written
    back = load_scannet(paths["mesh"])  # the PLY path works as well as the folder
    # floor box: its 8 corners average to its centre (0.5, 1.25, -0.0625)
    assert back.meta["scannet"]["translation"] == [-0.5, -1.25, 0.0625]
    assert back.meta["scannet"]["normalization"] == "humanise"
    np.testing.assert_array_equal(back.mesh.vertices,
                                  scene.mesh.vertices.astype(np.float32) + [-0.5, -1.25, 0.0625])
    floor = back.instances_by_label("floor")[0]
    assert floor.aabb[1, 2] == 0.0625 and floor.aabb[0, 2] == -0.0625


def test_files_have_the_real_layout(written):
    _, paths = written
    head = paths["mesh"].read_bytes()[:400].split(b"end_header\n")[0].decode().splitlines()
    assert [h for h in head if not h.startswith("comment")] == [
        "ply", "format binary_little_endian 1.0", "element vertex 40", "property float x",
        "property float y", "property float z", "property uchar red", "property uchar green",
        "property uchar blue", "property uchar alpha", "element face 60",
        "property list uchar int vertex_indices"]
    lab = paths["labels"].read_bytes()[:400].decode("ascii", "replace")
    assert "property uchar alpha\nproperty ushort label\nelement face 60\n" in lab
    # 40 vertices * (3*4 + 4 + 2) bytes + 60 faces * (1 + 3*4) after the header
    body = paths["labels"].read_bytes().split(b"end_header\n", 1)[1]
    assert len(body) == 40 * 18 + 60 * 13
    agg = json.loads(paths["aggregation"].read_text())
    assert set(agg) == {"sceneId", "appId", "segGroups", "segmentsFile"}
    assert set(agg["segGroups"][0]) == {"id", "objectId", "segments", "label"}
    assert agg["segmentsFile"] == "scannet.scene0042_00_vh_clean_2.0.010000.segs.json"
    segs = json.loads(paths["segs"].read_text())
    assert set(segs) == {"params", "sceneId", "segIndices"} and len(segs["segIndices"]) == 40
    header = paths["tsv"].read_text().splitlines()[0].split("\t")
    assert {"raw_category", "category", "nyu40id", "nyu40class"} <= set(header)
    labels = read_ply(paths["labels"])["vertex"]["label"]
    assert labels.dtype == np.dtype("<u2") and set(labels.tolist()) == {1, 2, 5, 6, 7}
    assert not list(paths["mesh"].parent.glob(".*part"))  # temporary names are gone
    assert is_scannet(paths["mesh"].parent) and is_scannet(paths["labels"])


def test_load_scene_dispatches_to_scannet(written):
    _, paths = written
    for source in (paths["mesh"].parent, paths["mesh"], paths["labels"], paths["aggregation"]):
        assert len(load_scene(source).instances) == 5


def test_procedural_demo_room_round_trip(tmp_path):
    room = demo_scene("demo:living_room")
    write_scannet(room, tmp_path / "scene0100_00", "scene0100_00")
    back = load_scannet(tmp_path / "scene0100_00", normalize=False)
    np.testing.assert_array_equal(back.mesh.triangles, room.mesh.triangles.astype(np.float32))
    np.testing.assert_array_equal(back.face_instance, room.face_instance)
    assert [(i.id, i.label, i.nyu40) for i in back.instances] == \
        [(i.id, i.label, i.nyu40) for i in room.instances]
    floor = np.isin(back.face_instance, [i.id for i in back.instances_by_label("floor")])
    floor_verts = np.unique(back.mesh.faces[floor])
    expected = -back.mesh.vertices[floor_verts].mean(0)
    assert load_scannet(tmp_path / "scene0100_00").meta["scannet"]["translation"] == \
        pytest.approx(expected.tolist(), abs=1e-12)


def test_shared_vertices_are_split_on_write(tmp_path):
    # two triangles of different instances sharing an edge, plus an unlabelled one
    verts = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0, 0]], float)
    faces = np.array([[0, 1, 2], [0, 2, 3], [1, 4, 2]])
    scene = Scene(trimesh.Trimesh(verts, faces, process=False), [("floor", [0]), ("rug", [1])])
    write_scannet(scene, tmp_path)
    back = load_scannet(tmp_path, normalize=False)
    np.testing.assert_array_equal(back.face_instance, scene.face_instance)
    np.testing.assert_array_equal(back.mesh.triangles, scene.mesh.triangles)
    np.testing.assert_array_equal(back.mesh.vertices[:5], verts)  # originals keep their index
    assert len(back.mesh.vertices) == 9  # copies: vertex 0 once, 1 once, 2 twice (3 owners)


# -- a scene written byte by byte, independently of the writer --------------------------------
VERTS = [(1, 2, 0.25), (3, 2, 0.25), (3, 4, 0.25), (1, 4, 0.25),  # floor quad
         (2, 3, 0.75), (2.5, 3, 0.75), (2, 3.5, 1.25)]  # chair triangle
FACES = [(0, 1, 2), (0, 2, 3), (4, 5, 6), (0, 1, 4)]  # the last spans floor (0, 1) and chair (4)


def ply_bytes(with_label: bool = False, quad: bool = False) -> bytes:
    head = ["ply", "format binary_little_endian 1.0", "comment VCGLIB generated",
            f"element vertex {len(VERTS)}", "property float x", "property float y",
            "property float z", "property uchar red", "property uchar green",
            "property uchar blue", "property uchar alpha"]
    head += ["property ushort label"] * with_label
    faces = [(0, 1, 2, 3), (4, 5, 6), (0, 1, 4)] if quad else FACES
    head += [f"element face {len(faces)}", "property list uchar int vertex_indices",
             "end_header"]
    out = ("\n".join(head) + "\n").encode()
    for k, v in enumerate(VERTS):
        out += struct.pack("<3f4B", *v, 10 * k, 20 * k, 30 * k, 255)
        if with_label:
            out += struct.pack("<H", 20 if k < 4 else 5)  # floor mat counts as floor
    for f in faces:
        out += struct.pack(f"<B{len(f)}i", len(f), *f)
    return out


def write_tiny(folder: Path, groups: list, seg=(7, 7, 7, 7, 40, 40, 40), **kw) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "scene0001_00_vh_clean_2.ply").write_bytes(ply_bytes(quad=kw.get("quad", False)))
    if kw.get("labels"):
        (folder / "scene0001_00_vh_clean_2.labels.ply").write_bytes(ply_bytes(True))
    agg = {"sceneId": "scannet.scene0001_00", "appId": "Aggregator.v2", "segGroups": [
        {"id": k, "objectId": k, "segments": s, "label": lab} for k, (lab, s) in
        enumerate(groups)], "segmentsFile": "scannet.scene0001_00_vh_clean_2.0.010000.segs.json"}
    (folder / "scene0001_00.aggregation.json").write_text(json.dumps(agg))
    segs = {"params": {"kThresh": "0.0001"}, "sceneId": "scene0001_00", "segIndices": list(seg)}
    (folder / "scene0001_00_vh_clean_2.0.010000.segs.json").write_text(json.dumps(segs))
    return folder


def test_reads_hand_packed_files(tmp_path):
    folder = write_tiny(tmp_path / "scene0001_00", [("floor", [7]), ("chair", [40])])
    scene = load_scannet(folder)
    assert scene.meta["scannet"]["translation"] == [-2.0, -3.0, -0.25]  # floor quad mean
    np.testing.assert_array_equal(scene.mesh.vertices[4], [0.0, 0.0, 0.5])
    np.testing.assert_array_equal(scene.vertex_colors[3], [30, 60, 90])
    floor, chair = scene.instances
    assert (floor.label, floor.nyu40, chair.label, chair.nyu40) == ("floor", 2, "chair", 5)
    np.testing.assert_array_equal(floor.faces, [0, 1, 3])  # majority: face 3 has 2 floor verts
    np.testing.assert_array_equal(chair.faces, [2])
    strict = load_scannet(folder, face_rule="all")
    np.testing.assert_array_equal(strict.face_instance, [0, 0, 1, -1])


def test_labels_ply_drives_floor_and_classes(tmp_path):
    # the aggregation calls the floor "carpet"; labels.ply says floor mat (20) and chair (5)
    folder = write_tiny(tmp_path / "s", [("carpet", [7]), ("thing", [40])], labels=True)
    scene = load_scannet(folder)
    assert scene.meta["scannet"]["translation"] == [-2.0, -3.0, -0.25]
    assert [i.nyu40 for i in scene.instances] == [20, 5]


def test_tsv_maps_raw_labels(tmp_path):
    # without the tsv the label is guessed (a stool is a chair here), with it ScanNet decides
    # (its row for "stool" says otherprop, 40)
    folder = write_tiny(tmp_path / "s", [("floor", [7]), ("stool", [40])])
    assert load_scannet(folder).instances[1].nyu40 == 5
    tsv = "id\traw_category\tcategory\tcount\tnyu40id\tnyu40class\n" \
          "1\tstool\tstool\t3\t40\totherprop\n"
    (tmp_path / "scannetv2-labels.combined.tsv").write_text(tsv)  # in the parent folder
    assert load_scannet(folder).instances[1].nyu40 == 40


def test_quads_are_fanned(tmp_path):
    folder = write_tiny(tmp_path / "s", [("floor", [7]), ("chair", [40])], quad=True)
    scene = load_scannet(folder)
    np.testing.assert_array_equal(scene.mesh.faces, [[0, 1, 2], [0, 2, 3], [4, 5, 6], [0, 1, 4]])


def test_missing_segments_are_named(tmp_path):
    folder = write_tiny(tmp_path / "s", [("floor", [7]), ("chair", [40, 99, 123])])
    with pytest.raises(MissingSegmentsError, match=r"group 1 \('chair'\).*\[99, 123\]"):
        load_scannet(folder)


def test_no_floor(tmp_path):
    folder = write_tiny(tmp_path / "s", [("table", [7]), ("chair", [40])])
    with pytest.raises(NoFloorError, match="no floor"):
        load_scannet(folder)
    with pytest.warns(UserWarning, match="no floor"):
        scene = load_scannet(folder, no_floor="min_z")
    assert scene.bounds[0, 2] == 0.0
    assert load_scannet(folder, normalize=False).bounds[0, 2] == 0.25


def test_bad_inputs(tmp_path):
    folder = write_tiny(tmp_path / "s", [("floor", [7])], seg=(7, 7, 7))
    with pytest.raises(SceneError, match="3 segIndices for a mesh of 7 vertices"):
        load_scannet(folder)
    cloud = tmp_path / "c" / "scene0002_00_vh_clean_2.ply"
    cloud.parent.mkdir()
    head = b"ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty float x\n" \
           b"property float y\nproperty float z\nend_header\n"
    cloud.write_bytes(head + struct.pack("<6f", 0, 0, 0, 1, 1, 1))
    with pytest.raises(PointCloudError, match="point cloud"):
        load_scannet(cloud)
    with pytest.raises(FileNotFoundError, match="scene0003_00"):
        load_scannet(tmp_path / "scene0003_00")
    truncated = tmp_path / "t" / "scene0004_00_vh_clean_2.ply"
    truncated.parent.mkdir()
    truncated.write_bytes(ply_bytes()[:-5])
    with pytest.raises(SceneError, match="truncated"):
        load_scannet(truncated)


def test_ply_reader_formats(tmp_path):
    mesh = trimesh.creation.box()
    for encoding in ("ascii", "binary"):
        path = tmp_path / f"box_{encoding}.ply"
        path.write_bytes(mesh.export(file_type="ply", encoding=encoding))
        ply = read_ply(path)
        np.testing.assert_allclose(np.stack([ply["vertex"][c] for c in "xyz"], 1), mesh.vertices)
        np.testing.assert_array_equal(ply["faces"], mesh.faces)
    big = b"ply\nformat binary_big_endian 1.0\nelement vertex 3\nproperty double x\n" \
          b"property double y\nproperty double z\nelement face 1\n" \
          b"property list uchar uint vertex_indices\nend_header\n"
    big += struct.pack(">9d", 0, 0, 0, 1, 0, 0, 0, 1, 0) + struct.pack(">B3I", 3, 0, 1, 2)
    (tmp_path / "big.ply").write_bytes(big)
    ply = read_ply(tmp_path / "big.ply")
    assert ply["vertex"]["x"].tolist() == [0, 1, 0] and ply["faces"].tolist() == [[0, 1, 2]]


def test_axis_alignment(tmp_path):
    folder = write_tiny(tmp_path / "scene0001_00", [("floor", [7]), ("chair", [40])])
    (folder / "scene0001_00.txt").write_text(
        "sceneType = Living room\naxisAlignment = 0 -1 0 0 1 0 0 0 0 0 1 0 0 0 0 1\n")
    scene = load_scannet(folder, axis_align=True, normalize=False)
    np.testing.assert_array_equal(scene.mesh.vertices[0], [-2, 1, 0.25])  # (1, 2) turned 90 deg
