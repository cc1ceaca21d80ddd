"""Primitive furniture (sizes, supports, determinism) and the real model sources (Poly Haven
glTF in ../shared/data, Debian's sweethome3d-furniture when installed)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from scenes import furniture, models
from scenes.furniture import KINDS, footprint, make_furniture, sample_params, support_surface
from scenes.mesh_io import MissingTextureWarning

SEATED = ("chair", "armchair", "sofa", "bed", "stool", "toilet", "bench")
NYU40 = {"chair": 5, "armchair": 5, "sofa": 6, "bed": 4, "table": 7, "coffee_table": 7,
         "desk": 14, "stool": 5, "cabinet": 3, "wardrobe": 3, "nightstand": 32, "bookshelf": 10,
         "toilet": 33, "bench": 39}
# realistic ranges (m) the seeded variations must stay in: seat or mattress top, overall height
SEAT_RANGE = {"chair": (0.43, 0.48), "armchair": (0.40, 0.45), "sofa": (0.42, 0.45),
              "bed": (0.50, 0.60), "stool": (0.44, 0.62), "toilet": (0.40, 0.44),
              "bench": (0.43, 0.47)}
TOP_RANGE = {"table": (0.72, 0.76), "desk": (0.72, 0.76), "coffee_table": (0.38, 0.46),
             "bookshelf": (1.6, 2.1), "wardrobe": (1.9, 2.2)}


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_every_kind_fits_its_footprint_and_is_light(kind):
    for seed in range(5):
        mesh = make_furniture(kind, seed=seed)
        w, d = footprint(kind, mesh.metadata["furniture"]["params"])
        lo, hi = mesh.bounds
        np.testing.assert_allclose([lo[0], lo[1], hi[0], hi[1]], [-w / 2, -d / 2, w / 2, d / 2],
                                   atol=1e-9)
        assert lo[2] == 0.0
        assert 12 <= len(mesh.faces) <= 400  # "hundreds of faces" at most
        assert mesh.visual.kind == "vertex" and len(mesh.visual.vertex_colors) == len(mesh.vertices)
        meta = mesh.metadata["furniture"]
        assert meta["kind"] == kind and meta["nyu40"] == NYU40[kind] == KINDS[kind].nyu40


@pytest.mark.parametrize("kind", SEATED)
def test_seat_heights_are_realistic_and_match_the_geometry(kind):
    lo, hi = SEAT_RANGE[kind]
    for seed in range(20):
        params = sample_params(kind, seed)
        mesh = make_furniture(kind, params)
        supports = support_surface(kind, params)
        assert supports and {s.action for s in supports} <= {"sit", "lie"}
        for s in supports:
            assert lo <= s.height <= hi
            # a ray down through the support's centre meets the mesh at the support height
            # (a bed's duvet lies up to 3 cm above the mattress top)
            cx, cy = (s.rect[0] + s.rect[2]) / 2, (s.rect[1] + s.rect[3]) / 2
            hits, _, _ = mesh.ray.intersects_location([[cx, cy, 3.0]], [[0, 0, -1.0]])
            assert s.height - 1e-6 <= hits[:, 2].max() <= s.height + 0.031
            assert s.rect[0] < s.rect[2] and s.rect[1] < s.rect[3]
        assert mesh.metadata["furniture"]["supports"] == [s.to_dict() for s in supports]


def test_sizes_of_the_main_pieces():
    for seed in range(20):
        sofa = sample_params("sofa", seed)
        assert 1.6 <= sofa["width"] <= 2.2
        bed = make_furniture("bed", seed=seed).metadata["furniture"]["params"]
        assert 0.9 <= bed["width"] <= 1.8 and 1.96 <= bed["length"] <= 2.16
        for kind, (lo, hi) in TOP_RANGE.items():
            top = make_furniture(kind, seed=seed).bounds[1, 2]
            assert lo - 1e-9 <= top <= hi + 1e-9, (kind, top)
    # the chair has a back: its top at the rear (-y) is well above the seat
    chair = make_furniture("chair")
    rear = chair.vertices[chair.vertices[:, 1] < -0.2]
    assert rear[:, 2].max() > 0.8
    assert support_surface("table") == [] and support_surface("bookshelf") == []


def test_same_parameters_same_mesh_and_seeds_vary():
    a, b = make_furniture("bookshelf", seed=4), make_furniture("bookshelf", seed=4)
    np.testing.assert_array_equal(a.vertices, b.vertices)
    np.testing.assert_array_equal(a.visual.vertex_colors, b.visual.vertex_colors)
    assert len({tuple(sorted((k, str(v)) for k, v in sample_params("sofa", s).items()))
                for s in range(10)}) == 10
    assert furniture.sofa(width=2.0).bounds[1, 0] == pytest.approx(1.0)
    assert furniture.chair(seed=3).metadata["furniture"]["params"] == sample_params("chair", 3)


def test_bad_kind_and_parameter_names():
    with pytest.raises(KeyError, match="unknown furniture kind 'throne'"):
        make_furniture("throne")
    with pytest.raises(KeyError, match="unknown parameters \\['legs'\\]"):
        make_furniture("chair", {"legs": 3})


# -- real models ----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def polyhaven():
    if len(models.polyhaven_models()) < len(models.POLYHAVEN):
        pytest.skip("../shared/data/furniture is absent: the Poly Haven models are needed here")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MissingTextureWarning)
        return {n: models.load_polyhaven(n) for n in models.POLYHAVEN}


# plausible (width, depth, height) ranges in metres
PLAUSIBLE = {"painted_wooden_stool": ((0.3, 0.5), (0.3, 0.5), (0.45, 0.75)),
             "sofa_03": ((1.6, 3.0), (0.7, 1.1), (0.7, 1.2)),
             "wooden_table_02": ((0.8, 1.6), (0.5, 1.0), (0.7, 0.8)),
             "wooden_bookshelf_worn": ((0.8, 1.6), (0.25, 0.7), (1.5, 2.3)),
             "painted_wooden_cabinet": ((0.6, 1.4), (0.3, 0.7), (0.7, 1.3))}


@pytest.mark.parametrize("name", sorted(models.POLYHAVEN))
def test_polyhaven_models_load_z_up_with_plausible_sizes(polyhaven, name):
    mesh = polyhaven[name]
    for size, (lo, hi) in zip(mesh.extents, PLAUSIBLE[name], strict=True):
        assert lo <= size <= hi, (name, mesh.extents)
    lo, hi = mesh.bounds
    assert lo[2] == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose((lo + hi)[:2] / 2, 0.0, atol=1e-9)
    colours = np.asarray(mesh.visual.vertex_colors)[:, :3]
    assert len(np.unique(colours, axis=0)) > 50  # the diffuse texture, sampled at the vertices
    assert mesh.metadata["model"]["label"] == models.POLYHAVEN[name]


def test_polyhaven_sofa_faces_plus_y_and_has_a_seat(polyhaven):
    sofa = polyhaven["sofa_03"]
    high = sofa.vertices[sofa.vertices[:, 2] > 0.85]
    assert high[:, 1].mean() < -0.1  # the back is at -y: the front faces +y
    seat = sofa.metadata["model"]["supports"][0]
    assert seat["action"] == "sit" and 0.4 <= seat["height"] <= 0.62
    stool = polyhaven["painted_wooden_stool"].metadata["model"]["supports"][0]
    top = polyhaven["painted_wooden_stool"].bounds[1, 2]
    assert stool["height"] == pytest.approx(top, abs=0.02)


def test_missing_textures_warn(polyhaven):
    models._polyhaven.cache_clear()
    with pytest.warns(MissingTextureWarning, match="nor_gl"):
        models.load_polyhaven("wooden_table_02")
    assert models.load_model("polyhaven:wooden_table_02").extents == pytest.approx(
        polyhaven["wooden_table_02"].extents)


def test_missing_data_root_is_reported(tmp_path):
    with pytest.raises(models.ModelNotAvailable, match="not found"):
        models.load_polyhaven("sofa_03", root=tmp_path)
    with pytest.raises(KeyError, match="unknown model source"):
        models.load_model("ikea:billy")


def test_properties_parser():
    text = "# c\n! c\nid#1=A\\u00e9 b\nname#1 = Long \\\n    name\nwidth#1: 12.5\n"
    assert models._read_properties(text) == {"id#1": "A\u00e9 b", "name#1": "Long name",
                                             "width#1": "12.5"}


def test_sweethome3d_absent_says_how_to_install(tmp_path):
    assert not models.sweethome3d_available(tmp_path)
    with pytest.raises(models.ModelNotAvailable, match="apt-get install sweethome3d-furniture"):
        models.sweethome3d_catalog(tmp_path)


def test_sweethome3d_models_scale_to_the_catalog():
    if not models.sweethome3d_available():
        pytest.skip("Debian's sweethome3d-furniture is not installed")
    catalog = models.sweethome3d_catalog()
    assert len(catalog) > 100
    chairs = models.sweethome3d_catalog(name="armchair")
    assert chairs and all("armchair" in e.name.lower() for e in chairs)
    entry = chairs[0]
    mesh = models.load_sweethome3d(entry)
    np.testing.assert_allclose(mesh.extents, np.array([entry.width, entry.depth,
                                                       entry.height]) / 100, rtol=1e-6)
    assert mesh.bounds[0, 2] == pytest.approx(0.0, abs=1e-9)
    info = mesh.metadata["model"]
    assert info["label"] == "armchair" and info["nyu40"] == 5
    assert info["supports"] and 0.3 <= info["supports"][0]["height"] <= 0.6
    assert models.load_model(entry.source).extents == pytest.approx(mesh.extents)
