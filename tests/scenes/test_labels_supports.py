"""Names from files -> NYU40 classes and sit / lie kinds (one synonym table), and the bounded
support estimation of real models (`scenes.models.estimate_supports`)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
import trimesh

from scenes import models
from scenes.labels import (
    EXTRA_KINDS,
    NYU40_NAMES,
    SYNONYMS,
    furniture_kind,
    guess_nyu40,
    label_class,
    label_words,
    nyu40_id,
)
from scenes.mesh_frame import FrameGuessWarning
from scenes.mesh_io import MissingTextureWarning

DATA = Path(__file__).resolve().parents[1] / "data" / "blendswap_cc0"


def real(name: str, **kw) -> trimesh.Trimesh:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FrameGuessWarning)
        warnings.simplefilter("ignore", MissingTextureWarning)
        return models.load_mesh_file(DATA / name / f"{name}.obj", **kw)


@pytest.mark.parametrize("name, words, nyu40", [
    ("oakChair", ["oak", "chair"], "chair"), ("couch", ["couch"], "sofa"),
    ("bed3", ["bed"], "bed"), ("Settee_02", ["settee"], "sofa"),
    ("bedsideTable2", ["bedside", "table"], "night stand"),
    ("chairWithCushion", ["chair", "with", "cushion"], "chair"),
    ("L_shaped_sofa", ["l", "shaped", "sofa"], "sofa"),
    ("office-chair.001", ["office", "chair"], "chair"), ("loveseat_1k", ["loveseat"], "sofa"),
    ("DiningChair", ["dining", "chair"], "chair"), ("ArmChair", ["arm", "chair"], "chair"),
    ("bookcase", ["bookcase"], "bookshelf"), ("Wardrobe_2", ["wardrobe"], "cabinet"),
    ("desk", ["desk"], "desk"), ("night stand", ["night", "stand"], "night stand"),
    ("toiletBrush", ["toilet", "brush"], "otherprop"),  # a brush, not a toilet
    ("tableFan", ["table", "fan"], "otherprop"), ("benches", ["benches"], "otherfurniture"),
    ("chest of drawers", ["chest", "of", "drawers"], "dresser"),
    ("XMLFile", ["xml", "file"], "otherfurniture"),
])
def test_names_split_and_map_to_nyu40(name, words, nyu40):
    assert label_words(name) == words
    assert NYU40_NAMES[guess_nyu40(name) - 1] == nyu40
    assert NYU40_NAMES[nyu40_id(name) - 1] == nyu40


def test_one_synonym_table_for_classes_and_seats():
    kinds = {"couch": "sofa", "settee": "sofa", "loveseat": "sofa", "armchair": "armchair",
             "stool": "stool", "bench": "bench", "office chair": "chair",
             "dining chair": "chair", "Settee_02": "sofa", "bed3": "bed", "oakChair": "chair"}
    assert {k: label_class(k) for k in kinds} == kinds
    # every sit / lie kind is a canonical name of the table, which also gives its NYU40 class
    canonical = set(SYNONYMS.values())
    assert set(models._SIT_BAND) <= canonical
    assert models._LIE.issubset(models._SIT_BAND)
    assert set(EXTRA_KINDS) <= canonical
    assert furniture_kind("Toilet brush") is None and furniture_kind("Corner sofa") == "sofa"


def test_names_give_real_models_their_supports():
    couch, chair = real("couch"), real("chair2")
    for label in ("couch", "Settee_02", "sofa"):
        assert [s.action for s in models.estimate_supports(couch, label)] == ["sit", "lie"]
    (seat,) = models.estimate_supports(chair, "oakChair")
    assert seat.action == "sit" and 0.38 <= seat.height <= 0.5
    assert [s.action for s in models.estimate_supports(real("bed3"), "bed3")] == ["sit", "lie"]
    assert models.estimate_supports(couch, "couch table") == []  # a table: nobody sits on it


def test_support_grid_is_bounded():
    fine, step = models.support_grid(np.array([[-1.15, -1.0, 0], [1.15, 1.0, 1]]))
    assert step == models.SUPPORT_STEP and len(fine) == 115 * 100  # a double bed: 2 cm
    for size in ((30.0, 30.0), (207.4, 87.6), (1e4, 1e-3), (1e-6, 1e-6)):
        xy, step = models.support_grid(np.array([[0, 0, 0], [size[0], size[1], 1.0]]))
        assert 1 <= len(xy) <= models.SUPPORT_MAX_RAYS, size
        assert step >= max(models.SUPPORT_STEP, np.sqrt(size[0] * size[1]
                                                        / models.SUPPORT_MAX_RAYS)) - 1e-12
        assert (xy >= 0).all() and (xy[:, 0] <= size[0]).all() and (xy[:, 1] <= size[1]).all()


def test_supports_are_estimated_in_metres_after_scaling(monkeypatch):
    metres = real("couch")  # read in cm -> metres
    raw = real("couch", units=1.0)  # file units taken as metres: a 207 m couch
    cast: list[int] = []
    cls = type(raw.ray)
    original = cls.intersects_location

    def counting(self, origins, *args, **kwargs):
        cast.append(len(origins))
        return original(self, origins, *args, **kwargs)

    monkeypatch.setattr(cls, "intersects_location", counting)
    assert models.estimate_supports(raw, "couch") == []  # 207 m: no seat in 0.3-0.6 m
    assert cast[-1] <= models.SUPPORT_MAX_RAYS  # and a bounded grid (2 cm: 45 million rays)
    scaled = models.estimate_supports(raw, "couch", scale=0.01)  # the layout's "scale": 0.01
    direct = models.estimate_supports(metres, "couch")
    assert cast[-1] == cast[-2] and len(cast) == 3  # same metre grid as the metre mesh
    assert [s.action for s in scaled] == ["sit", "lie"]
    assert scaled[0].height * 0.01 == pytest.approx(direct[0].height, abs=1e-3)
    np.testing.assert_allclose(np.array(scaled[0].rect) * 0.01, direct[0].rect, atol=1e-3)
