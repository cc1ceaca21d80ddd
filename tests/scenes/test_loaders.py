"""Generic mesh loading and `load_scene` dispatch, on synthetic files and the real CC0 furniture."""

from __future__ import annotations

import sys
import types
import warnings
from pathlib import Path

import numpy as np
import pytest
import trimesh

from scenes import mesh_io, models
from scenes.labels import clean_label, guess_nyu40
from scenes.loaders import load_scene
from scenes.mesh_io import (
    Y_UP_TO_Z_UP,
    EmptySceneError,
    MissingTextureWarning,
    NonFiniteVertexError,
    PointCloudError,
    UnknownFormatError,
    load_mesh,
)
from scenes.scannet import write_scannet
from scenes.scene import Scene

FURNITURE = Path(__file__).resolve().parents[2].parent / "shared/data/furniture"
# measured on the Poly Haven files (z-up, metres): width (x), depth (y), height (z)
MODELS = {
    "sofa_03": ("sofa", (2.5, 3.0), (0.8, 1.0), (1.0, 1.2)),  # 2.73 x 0.93 x 1.12
    "painted_wooden_stool": ("chair", (0.3, 0.5), (0.3, 0.5), (0.5, 0.65)),  # seat 0.58
    "wooden_table_02": ("table", (1.0, 1.3), (0.6, 0.8), (0.7, 0.85)),  # 1.13 x 0.71 x 0.80
    "wooden_bookshelf_worn": ("bookshelf", (1.2, 1.5), (0.5, 0.7), (1.9, 2.2)),  # 2.06 high
    "painted_wooden_cabinet": ("cabinet", (1.1, 1.3), (0.55, 0.7), (1.1, 1.3)),  # 1.18 high
}


@pytest.fixture(scope="module")
def furniture() -> Path:
    if not FURNITURE.is_dir():
        pytest.skip("../shared/data/furniture is absent: the real CC0 models are needed here")
    return FURNITURE


def quiet_load(path: Path, **kw) -> Scene:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MissingTextureWarning)
        return load_mesh(path, **kw)


@pytest.mark.parametrize("stem", sorted(MODELS))
def test_furniture_loads_as_one_labelled_object(furniture, stem):
    nyu_name, width, depth, height = MODELS[stem]
    with pytest.warns(MissingTextureWarning) as record:
        scene = load_scene(furniture / f"{stem}_1k.gltf")
    assert len(record) == 1  # one warning per file, naming every missing map
    assert f"textures/{stem}_nor_gl_1k.jpg" in str(record[0].message)
    assert len(scene.instances) == 1
    inst = scene.instances[0]
    assert (inst.label, inst.nyu40_name) == (stem, nyu_name)
    assert scene.instances_by_label(nyu_name) == [inst]
    assert np.array_equal(inst.faces, np.arange(len(scene.mesh.faces)))
    size = inst.aabb[1] - inst.aabb[0]
    for value, (lo, hi) in zip(size, (width, depth, height), strict=True):
        assert lo <= value <= hi, (stem, size)
    assert scene.bounds[0, 2] == 0.0  # standing on the floor
    # the diffuse texture became vertex colours (not one flat grey)
    assert len(np.unique(scene.vertex_colors, axis=0)) > 100


def test_sofa_seat_and_front(furniture):
    scene = quiet_load(furniture / "sofa_03_1k.gltf")
    hits, _, _ = scene.mesh.ray.intersects_location([[0, 0.2, 3], [0, -0.3, 3]], [[0, 0, -1]] * 2)
    seat, back = hits[hits[:, 1] > 0, 2].max(), hits[hits[:, 1] < 0, 2].max()
    assert 0.45 < seat < 0.65 and back > 0.85  # glTF front (+z) is +y after the y-up rotation


def test_cabinet_parts_merge_or_split(furniture):
    path = furniture / "painted_wooden_cabinet_1k.gltf"
    assert len(quiet_load(path).instances) == 1  # doors and drawers belong to the cabinet
    parts = quiet_load(path, split=True)
    assert sorted(i.label for i in parts.instances) == [
        "painted_wooden_cabinet", "painted_wooden_cabinet_door_01",
        "painted_wooden_cabinet_door_02", "painted_wooden_cabinet_drawer_01",
        "painted_wooden_cabinet_drawer_02"]
    assert {i.nyu40_name for i in parts.instances} == {"cabinet", "door"}  # drawers: cabinet


def test_furniture_in_one_glb_scene(furniture, tmp_path):
    # place the five models in a room-like z-up scene, export as (y-up) GLB, read it back
    room = trimesh.Scene()
    for k, stem in enumerate(sorted(MODELS)):
        mesh = quiet_load(furniture / f"{stem}_1k.gltf").mesh.copy()
        mesh.apply_translation([3.0 * k, 0, 0])
        mesh.apply_transform(np.linalg.inv(Y_UP_TO_Z_UP))
        room.add_geometry(mesh, geom_name=stem, node_name=stem)
    path = tmp_path / "room.glb"
    path.write_bytes(room.export(file_type="glb"))
    scene = load_mesh(path)
    assert sorted(i.label for i in scene.instances) == sorted(MODELS)
    for inst in scene.instances:
        assert inst.nyu40_name == MODELS[inst.label][0]
        assert MODELS[inst.label][3][0] <= inst.aabb[1, 2] - inst.aabb[0, 2] <= \
            MODELS[inst.label][3][1]
    assert scene.bounds[0, 2] == pytest.approx(0.0)


def box(extents, colour=(200, 30, 40, 255)) -> trimesh.Trimesh:
    mesh = trimesh.creation.box(extents=extents)
    mesh.visual.vertex_colors = np.tile(np.array(colour, np.uint8), (8, 1))
    return mesh


def test_ply_box_keeps_colours_and_grounds(tmp_path):
    path = tmp_path / "crate.ply"
    path.write_bytes(box([1, 2, 0.5]).export(file_type="ply"))
    scene = load_scene(path)
    assert [(i.label, i.nyu40_name) for i in scene.instances] == [("crate", "otherfurniture")]
    np.testing.assert_array_equal(scene.vertex_colors, np.tile([200, 30, 40], (8, 1)))
    np.testing.assert_allclose(scene.bounds, [[-0.5, -1, 0], [0.5, 1, 0.5]])
    kept = load_mesh(path, ground=False, label="toy box")
    np.testing.assert_allclose(kept.bounds[:, 2], [-0.25, 0.25])
    assert (kept.instances[0].label, kept.instances[0].nyu40_name) == ("toy box", "box")


def test_obj_and_y_up(tmp_path):
    obj = tmp_path / "tall.obj"
    obj.write_text(box([1, 2, 0.5]).export(file_type="obj"))
    assert load_mesh(obj).bounds[1, 2] == pytest.approx(0.5)  # OBJ: z-up unless told
    assert load_mesh(obj, up="y").bounds[1, 2] == pytest.approx(2.0)
    glb = tmp_path / "tall.glb"
    glb.write_bytes(box([1, 2, 0.5]).export(file_type="glb"))
    scene = load_mesh(glb)  # glTF: y-up by default
    np.testing.assert_allclose(scene.bounds, [[-0.5, -0.25, 0], [0.5, 0.25, 2]], atol=1e-6)
    assert load_mesh(glb, up="z").bounds[1, 2] == pytest.approx(0.5)


def test_multi_node_glb_keeps_instances(tmp_path):
    room = trimesh.Scene()
    for name, x in (("chair", 0.0), ("chair.001", 1.0), ("table", 3.0)):
        room.add_geometry(box([0.5, 0.5, 0.5]), node_name=name, geom_name=name,
                          transform=trimesh.transformations.translation_matrix([x, 0, 0]))
    path = tmp_path / "room.glb"
    path.write_bytes(room.export(file_type="glb"))
    scene = load_scene(path)
    assert sorted((i.label, i.nyu40_name) for i in scene.instances) == [
        ("chair", "chair"), ("chair", "chair"), ("table", "table")]
    assert len(load_mesh(path, split=False, label="furniture").instances) == 1


def test_bad_files(tmp_path):
    with pytest.raises(FileNotFoundError, match="nothing.glb"):
        load_scene(tmp_path / "nothing.glb")
    (tmp_path / "points.xyz").write_text("0 0 0\n")
    with pytest.raises(UnknownFormatError, match=r"'\.xyz'.*\.glb"):
        load_scene(tmp_path / "points.xyz")
    cloud = tmp_path / "cloud.ply"
    cloud.write_bytes(trimesh.PointCloud(np.random.rand(5, 3)).export(file_type="ply"))
    with pytest.raises(PointCloudError, match="point cloud.*mesh is needed"):
        load_scene(cloud)
    (tmp_path / "empty.obj").write_text("# no geometry\n")
    with pytest.raises(EmptySceneError, match="empty scene"):
        load_scene(tmp_path / "empty.obj")
    mesh = box([1, 1, 1])
    mesh.vertices[3, 0] = np.nan
    (tmp_path / "nan.ply").write_bytes(mesh.export(file_type="ply", encoding="ascii"))
    with pytest.raises(NonFiniteVertexError, match="vertex 3 is not finite"):
        load_scene(tmp_path / "nan.ply")
    gltf = tmp_path / "lost.gltf"
    files = box([1, 1, 1]).export(file_type="gltf")
    for name, data in files.items():
        if not name.endswith(".bin"):
            (tmp_path / ("lost.gltf" if name.endswith(".gltf") else name)).write_bytes(data)
    with pytest.raises(FileNotFoundError, match=r"\.bin"):
        load_scene(gltf)
    with pytest.raises(UnknownFormatError, match="not a ScanNet scene folder"):
        load_scene(tmp_path)


def test_dispatch(tmp_path, monkeypatch):
    scene = load_mesh(_write(tmp_path / "a.ply", box([1, 1, 1])))
    saved = scene.save(tmp_path / "a")
    assert load_scene(saved).labels == ["a"]
    write_scannet(scene, tmp_path / "scene0007_00", "scene0007_00")
    assert load_scene(tmp_path / "scene0007_00", normalize=False).labels == ["a"]
    calls = []
    monkeypatch.setitem(sys.modules, "scenes.demo", types.SimpleNamespace(
        demo_scene=lambda name, **kw: calls.append(("demo", name, kw)) or scene))
    monkeypatch.setitem(sys.modules, "scenes.layout", types.SimpleNamespace(
        load_layout=lambda path, **kw: calls.append(("layout", Path(path).name, kw)) or scene))
    assert load_scene("demo:living_room", seed=3) is scene
    (tmp_path / "room.json").write_text("{}")
    assert load_scene(tmp_path / "room.json") is scene
    assert calls == [("demo", "demo:living_room", {"seed": 3}), ("layout", "room.json", {})]


def test_options_a_loader_does_not_take_are_named(tmp_path):
    with pytest.raises(TypeError, match=r"demo_scene does not take the option\(s\) \['seed'\]; "
                                        r"it takes no options"):
        load_scene("demo:living_room", seed=3)
    (tmp_path / "room.json").write_text("{}")
    with pytest.raises(TypeError, match=r"load_layout does not take .*\['base_dir', 'seed'\]"):
        load_scene(tmp_path / "room.json", seed=1, base_dir=tmp_path)
    ply_path = _write(tmp_path / "a.ply", box([1, 1, 1]))
    load_mesh(ply_path).save(tmp_path / "a")
    with pytest.raises(TypeError, match=r"Scene.load does not take .*\['normalize'\]"):
        load_scene(tmp_path / "a.scene.npz", normalize=False)
    with pytest.raises(TypeError, match=r"\['normalize'\]; it takes \['up', 'label', 'units', "
                                        r"'split', 'ground'\]"):
        load_scene(ply_path, normalize=False)
    assert load_scene(ply_path, label="crate").labels == ["crate"]  # options it takes still pass
    write_scannet(load_mesh(ply_path), tmp_path / "scene0001_00", "scene0001_00")
    with pytest.raises(TypeError, match=r"load_scannet does not take .*\['up'\]; it takes "
                                        r"\['normalize', "):
        load_scene(tmp_path / "scene0001_00", up="y")


def test_load_mesh_file_reads_as_load_mesh(tmp_path):
    """scenes.models.load_mesh_file shares load_mesh's reader: colours, grey, missing files."""
    coloured = _write(tmp_path / "crate.ply", box([1, 2, 0.5]))
    np.testing.assert_array_equal(models.load_mesh_file(coloured).visual.vertex_colors,
                                  np.tile([200, 30, 40, 255], (8, 1)))  # vertex colours kept
    plain = models.load_mesh_file(_write(tmp_path / "plain.stl", trimesh.creation.box()))
    np.testing.assert_array_equal(plain.visual.vertex_colors,
                                  np.tile(mesh_io.GREY, (len(plain.vertices), 1)))  # opaque grey
    obj = tmp_path / "tex.obj"
    obj.write_text("mtllib absent.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.warns(MissingTextureWarning, match="absent.mtl"):
        models.load_mesh_file(obj)
    with pytest.raises(FileNotFoundError, match="mesh file not found"):
        models.load_mesh_file(tmp_path / "nothing.glb")


def _write(path: Path, mesh: trimesh.Trimesh) -> Path:
    path.write_bytes(mesh.export(file_type=path.suffix.lstrip(".")))
    return path


def test_labels():
    assert clean_label("sofa_03_1k") == "sofa_03" and clean_label("chair.001") == "chair"
    cases = {"painted_wooden_stool": "chair", "wooden_bookshelf_worn": "bookshelf",
             "kitchen cabinets": "cabinet", "floor lamp": "lamp", "night stand": "night stand",
             "Office Chair": "chair", "blob": "otherfurniture", "floor": "floor"}
    from scenes.labels import NYU40_NAMES

    assert {k: NYU40_NAMES[guess_nyu40(k) - 1] for k in cases} == cases
