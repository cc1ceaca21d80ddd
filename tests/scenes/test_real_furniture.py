"""Real furniture meshes as users have them (tests/data/blendswap_cc0: Blend Swap CC-0 OBJ files
in centimetres, y-up): units and up axis from `units="auto"` / `up="auto"`, the report, the
implausible-size error, and a layout of five real models in mixed formats, units and axes."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest
import trimesh

from scenes import mesh_frame, mesh_up
from scenes.layout import LayoutError, load_layout
from scenes.loaders import load_scene
from scenes.mesh_frame import FrameGuessWarning, ImplausibleSizeError
from scenes.mesh_io import Y_UP_TO_Z_UP, MissingTextureWarning, join_parts, load_mesh, mesh_parts

DATA = Path(__file__).resolve().parents[1] / "data" / "blendswap_cc0"
# model -> (NYU40 class, (width, depth, height) ranges in metres of the real piece)
REAL = {
    "couch": ("sofa", (1.5, 2.5), (0.7, 1.1), (0.6, 1.1)),       # catalogue 207 x 88 x 86 cm
    "chair2": ("chair", (0.35, 0.6), (0.35, 0.65), (0.7, 1.1)),  # 40 x 49 x 87 cm
    "bed3": ("bed", (1.3, 2.2), (1.9, 2.4), (0.4, 1.3)),         # 202 x 228 x 114 cm
    "table": ("table", (1.2, 2.6), (0.6, 1.2), (0.65, 0.8)),     # 235 x 100 x 74 cm
    "bedsideTable2": ("night stand", (0.35, 0.7), (0.3, 0.6), (0.35, 0.7)),  # 49 x 48 x 45 cm
}


def obj(name: str) -> Path:
    return DATA / name / f"{name}.obj"


def file_vertices(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices `(V, 3)` and faces of a file in its own coordinates (nothing converted)."""
    parts, _ = mesh_parts(trimesh.load_scene(str(path), process=False))
    vertices, faces, _ = join_parts(parts)
    return vertices, faces


def quiet(fn, *args, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FrameGuessWarning)
        warnings.simplefilter("ignore", MissingTextureWarning)
        return fn(*args, **kw)


@pytest.mark.parametrize("name", sorted(REAL))
def test_real_models_load_at_their_real_size(name):
    nyu, *ranges = REAL[name]
    scene = quiet(load_scene, obj(name))
    (inst,) = scene.instances
    assert (inst.label, inst.nyu40_name) == (name, nyu)
    size = scene.bounds[1] - scene.bounds[0]
    for value, (lo, hi) in zip(size, ranges, strict=True):
        assert lo <= value <= hi, (name, size)
    frame = scene.meta["frame"]
    assert (frame["units"], frame["up"], scene.meta["up"]) == ("cm", "y", "y")
    # Blender's OBJ front is +z: once z-up the front faces +y, the back (tall part) is at -y
    if name in ("couch", "chair2", "bed3"):
        high = scene.mesh.vertices[scene.mesh.vertices[:, 2] > 0.8 * size[2]]
        assert high[:, 1].mean() < scene.mesh.bounds.mean(0)[1] - 0.05


def test_the_choice_is_reported_once_per_file():
    mesh_frame.forget_reports()
    with pytest.warns(FrameGuessWarning) as record:
        quiet_texture(load_mesh, obj("couch"))
        quiet_texture(load_mesh, obj("couch"))  # the same file again: no second warning
    guesses = [r for r in record if r.category is FrameGuessWarning]
    assert len(guesses) == 1
    text = str(guesses[0].message)
    assert text.startswith("couch.obj: read as centimetres, y-up (2.07 x 0.876 x 0.856 m).")
    assert "OBJ records no unit; in metres it would measure 207 x 87.6 x 85.6 m" in text
    assert "up: the header names the exporter; Blender's OBJ exporter writes y-up" in text
    with warnings.catch_warnings():
        warnings.simplefilter("error", FrameGuessWarning)
        quiet_texture(load_mesh, obj("couch"), units="cm", up="y")  # nothing guessed: silent
    mesh_frame.forget_reports()
    with pytest.warns(FrameGuessWarning, match="couch.obj: read as centimetres"):
        quiet_texture(load_mesh, obj("couch"))


def quiet_texture(fn, *args, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MissingTextureWarning)
        return fn(*args, **kw)


def test_a_wrong_unit_is_an_error_naming_size_and_fix():
    with pytest.raises(ImplausibleSizeError, match=(
            r"couch\.obj: with units='m' the model measures 207 x 87\.6 x 85\.6 m \(width x "
            r"depth x height, y-up\), not a plausible size for a piece of furniture or a prop "
            r"\(longest side 0\.05-4 m, height 0-3 m\); pass units='cm' \(2\.07 x 0\.876 x "
            r"0\.856 m\)")):
        quiet(load_scene, obj("couch"), units="m")
    # a number is metres per file unit, taken as given (the way out for odd sizes)
    big = quiet(load_mesh, obj("couch"), units=1.0)
    assert big.bounds[1, 0] - big.bounds[0, 0] == pytest.approx(207.4, abs=0.1)
    with pytest.raises(ValueError, match=r"couch\.obj: units: expected 'auto', 'm', 'cm', 'mm', "
                                         r"'in' or a positive number"):
        load_mesh(obj("couch"), units="feet")
    with pytest.raises(ValueError, match=r"up: expected 'auto', 'y' or 'z', got True"):
        load_mesh(obj("couch"), True)  # the old y_up=True, passed by position


def test_no_unit_fits_says_so(tmp_path):
    path = tmp_path / "sofa.ply"  # a "sofa" 5 km long: no unit makes it furniture
    path.write_bytes(trimesh.creation.box(extents=(5000.0, 900.0, 800.0)).export(file_type="ply"))
    with pytest.raises(ImplausibleSizeError, match=(
            r"sofa\.ply: the model measures 5e\+03 x 900 x 800 file units .* in no unit it is a "
            r"piece of furniture or a prop .*in mm 5 x 0\.9 x 0\.8 m.*no unit makes it plausible; "
            r"pass units=<metres per file unit>")):
        quiet(load_mesh, path)


def test_gltf_is_metres_and_y_up_unless_implausible(tmp_path):
    v, f = file_vertices(obj("bedsideTable2"))
    glb = tmp_path / "nightstand.glb"
    glb.write_bytes(trimesh.Trimesh(v * 0.01, f, process=False).export(file_type="glb"))
    with warnings.catch_warnings():
        warnings.simplefilter("error", FrameGuessWarning)  # the format said it all
        scene = load_mesh(glb)
    assert scene.bounds[1, 2] == pytest.approx(0.454, abs=0.002)
    cm = tmp_path / "nightstand_cm.glb"  # an exporter that ignored the glTF unit
    cm.write_bytes(trimesh.Trimesh(v, f, process=False).export(file_type="glb"))
    mesh_frame.forget_reports()
    with pytest.warns(FrameGuessWarning, match=r"glTF is metres by specification; in metres it "
                                               r"would measure 48\.6 x 48\.1 x 45\.4 m"):
        scene = load_mesh(cm)
    assert scene.meta["frame"]["units"] == "cm" and scene.bounds[1, 2] == pytest.approx(0.454,
                                                                                       abs=0.002)


def test_up_from_the_geometry_when_nothing_says(tmp_path):
    v, f = file_vertices(obj("chair2"))
    # a chair stands on its legs; lying on its back its centre of mass is outside its base
    assert mesh_up.stability(v, f, "y") > 0.05 > 0 > mesh_up.stability(v, f, "z")
    for up, verts in (("y", v), ("z", v @ Y_UP_TO_Z_UP[:3, :3].T)):
        path = tmp_path / f"seat_{up}.stl"  # STL: no unit, no exporter named, millimetres first
        path.write_bytes(trimesh.Trimesh(verts * 10, f, process=False).export(file_type="stl"))
        mesh_frame.forget_reports()
        with pytest.warns(FrameGuessWarning, match=rf"read as millimetres, {up}-up .*only "
                                                   rf"{up}-up does it stand stably"):
            scene = load_mesh(path)
        assert scene.bounds[1, 2] == pytest.approx(0.868, abs=0.002)


def test_a_weak_up_guess_gives_way_to_a_plausible_size(tmp_path):
    path = tmp_path / "plank.stl"  # z-up it would stand 3.5 m high: no unit makes that anything
    path.write_bytes(trimesh.creation.box(extents=(1.0, 0.5, 3.5)).export(file_type="stl"))
    mesh_frame.forget_reports()
    with pytest.warns(FrameGuessWarning, match=r"read as metres, y-up .* usually z-up, but z-up "
                                               r"no unit gives a plausible size and y-up one does"):
        scene = load_mesh(path)
    np.testing.assert_allclose(scene.bounds[1] - scene.bounds[0], [1.0, 3.5, 0.5], atol=1e-9)


def _layout(tmp_path: Path) -> Path:
    """Five real models: two OBJ as shipped (cm, y-up), the bed as PLY in metres z-up, the table
    as STL in millimetres z-up, the nightstand as GLB in metres (y-up); one "scale": 0.01."""
    rot = Y_UP_TO_Z_UP[:3, :3].T
    conversions = {"bed.ply": ("bed3", lambda v: v @ rot * 0.01),
                   "table.stl": ("table", lambda v: v @ rot * 10.0),
                   "nightstand.glb": ("bedsideTable2", lambda v: v * 0.01)}
    for target, (name, convert) in conversions.items():
        v, f = file_vertices(obj(name))
        out = trimesh.Trimesh(convert(v), f, process=False)
        (tmp_path / target).write_bytes(out.export(file_type=target.rsplit(".", 1)[1]))
    objects = [
        {"label": "couch", "file": str(obj("couch")), "position": [0.0, 1.9], "yaw": 180},
        {"label": "dining chair", "file": str(obj("chair2")), "position": [1.35, 0.3], "yaw": -90},
        {"label": "bed", "file": "bed.ply", "position": [-1.6, -1.2]},
        {"label": "table", "file": "table.stl", "position": [2.2, 0.3], "yaw": 90},
        {"label": "night stand", "file": "nightstand.glb", "position": [-2.7, 0.2]},
        # an old layout's way of fixing centimetres: the scale makes metres plausible
        {"label": "settee", "file": str(obj("couch")), "position": [0.5, -2.0], "scale": 0.01,
         "units": "auto", "up": "y"},
    ]
    path = tmp_path / "room.json"
    path.write_text(json.dumps({"room": {"width": 6.5, "depth": 5.0}, "objects": objects}))
    return path


def test_a_layout_of_real_models_in_mixed_units_and_axes(tmp_path):
    path = _layout(tmp_path)
    mesh_frame.forget_reports()
    with pytest.warns(FrameGuessWarning) as record:
        scene = quiet_texture(load_layout, path)
    said = [str(r.message) for r in record if r.category is FrameGuessWarning]
    # one per file and message; the GLB said its units and axis itself
    assert [s.split(":")[0] for s in said] == ["couch.obj", "chair2.obj", "bed.ply", "table.stl",
                                               "couch.obj"]
    assert "in metres with scale 0.01 it is a piece of furniture" in said[-1]
    recs = scene.meta["objects"]
    expect = {"2": ("sofa", "cm", "y", (1.5, 2.5), (0.6, 1.1), ["sit", "lie"]),
              "3": ("chair", "cm", "y", (0.35, 0.65), (0.7, 1.1), ["sit"]),
              "4": ("bed", "m", "z", (1.9, 2.4), (0.4, 1.3), ["sit", "lie"]),
              "5": ("table", "mm", "z", (1.2, 2.6), (0.65, 0.8), []),
              "6": ("night stand", "m", "y", (0.35, 0.7), (0.35, 0.7), []),
              "7": ("sofa", "x0.01", "y", (1.5, 2.5), (0.6, 1.1), ["sit", "lie"])}
    bands = {"sofa": (0.35, 0.6), "chair": (0.38, 0.55), "bed": (0.4, 0.7)}
    for key, (nyu, units, up, longest, height, actions) in expect.items():
        inst, rec = scene.instance(int(key)), recs[key]
        assert inst.nyu40_name == nyu, key
        size = inst.aabb[1] - inst.aabb[0]
        assert longest[0] <= size[:2].max() <= longest[1] and height[0] <= size[2] <= height[1]
        unit_name = units if key != "7" else "m"  # scale 0.01 x metres
        assert (rec["frame"]["units"], rec["frame"]["up"]) == (unit_name, up), key
        assert [s["action"] for s in rec["supports"]] == actions, key
        for s in rec["supports"]:
            assert bands[nyu][0] <= s["height"] <= bands[nyu][1], (key, s["height"])
            assert min(s["extents"]) > 0.25  # a real seat, not a sliver
    # the same couch read in cm and read in m with scale 0.01: the same seat, in metres
    assert recs["2"]["supports"][0]["height"] == pytest.approx(recs["7"]["supports"][0]["height"],
                                                               abs=0.005)
    assert scene.instances_by_label("sofa")  # what `hsi demo target=sofa` looks for


@pytest.mark.parametrize("field, value, message", [
    ("units", "feet", r"objects\[0\]\.units: expected 'auto', 'm', 'cm', 'mm', 'in' or a "
                      r"positive number \(metres per file unit\), got 'feet'"),
    ("units", 0, r"objects\[0\]\.units: .*got 0"),
    ("up", "x", r"objects\[0\]\.up: expected 'auto', 'y' or 'z', got 'x'"),
])
def test_layout_units_and_up_are_checked(field, value, message):
    from scenes.layout import Layout

    data = {"room": {"width": 4, "depth": 4},
            "objects": [{"label": "couch", "file": "couch.obj", "position": [0, 0], field: value}]}
    with pytest.raises(LayoutError, match=message):
        Layout.from_dict(data)
    data["objects"][0] = {"label": "sofa", "generator": "sofa", "position": [0, 0], "units": "cm"}
    with pytest.raises(LayoutError, match=r"objects\[0\]: 'units' and 'up' apply to a 'file'"):
        Layout.from_dict(data)


def test_layout_round_trips_units_and_up():
    from scenes.layout import Layout

    data = {"room": {"width": 4, "depth": 4}, "objects": [
        {"label": "couch", "file": "couch.obj", "position": [0, 0], "units": 0.01, "up": "y"},
        {"label": "chair", "file": "chair.ply", "position": [1, 1], "units": "mm"},
        {"label": "bed", "file": "bed.glb", "position": [1, 0]}]}
    layout = Layout.from_dict(data)
    assert [(o.units, o.up) for o in layout.objects] == [(0.01, "y"), ("mm", "auto"),
                                                         ("auto", "auto")]
    assert Layout.from_json(layout.to_json()) == layout
    saved = layout.to_dict()["objects"]
    assert "units" not in saved[2] and "up" not in saved[2] and "up" not in saved[1]


def test_a_layout_with_a_wrong_unit_names_the_object(tmp_path):
    data = {"room": {"width": 5, "depth": 5}, "objects": [
        {"label": "couch", "file": str(obj("couch")), "position": [0, 0], "units": "m"}]}
    path = tmp_path / "room.json"
    path.write_text(json.dumps(data))
    with pytest.raises(LayoutError, match=r"objects\[0\] \(couch\): .*couch\.obj: with "
                                          r"units='m' the model measures 207 x .*units='cm'"):
        quiet(load_layout, path)
