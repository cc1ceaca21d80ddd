"""hsi.synth.real_phrasing: shares measured from descriptions, the -ing forms of every verb the
engine's rewordings start with, and paraphrases that keep a caption's facts."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from hsi.synth.paraphrase import reword, split_clauses
from hsi.synth.real_phrasing import (
    Phrasing,
    PhrasingError,
    ing,
    load_phrasing,
    progressive,
    real_paraphrases,
)

KITML = Path(__file__).resolve().parents[3].parent / "shared/data/text/kitml_annotations.json"

TEXTS = ["A person is walking forwards.", "a person walks and then sits down.",
         "Someone waves, then claps.", "a human jumps and turns.", "the robot dances and spins.",
         "a person runs."]


def test_shares_are_counted_from_the_texts() -> None:
    p = Phrasing.from_texts(TEXTS)
    assert p.sentences == 6
    # 5 texts start with a known subject ("the robot" is not one): a person 3, someone 1, a human 1
    assert dict(p.subjects) == pytest.approx({"a person": 0.6, "someone": 0.2, "a human": 0.2})
    assert p.progressive == pytest.approx(1 / 5)
    # joined: "and then" 1, "then" 1, "and" 2 (the robot's counts: joins need no subject)
    assert dict(p.joins) == pytest.approx({"and then": 0.25, "then": 0.25, "and": 0.5})
    with pytest.raises(PhrasingError, match="too few to measure phrasing"):
        Phrasing.from_texts(["the robot dances."])


def test_the_kitml_layout_is_read_and_bad_files_are_named(tmp_path: Path) -> None:
    good = {"00001": {"annotations": [{"text": t} for t in TEXTS[:3]]},
            "00002": {"annotations": [{"text": t} for t in TEXTS[3:]]}}
    (tmp_path / "a.json").write_text(json.dumps(good))
    assert Phrasing.from_kitml(tmp_path / "a.json") == Phrasing.from_texts(TEXTS)
    (tmp_path / "b.json").write_text(json.dumps({"00001": {"annotations": [{"txt": "x"}]}}))
    with pytest.raises(PhrasingError, match="entry '00001' has no list of annotations"):
        Phrasing.from_kitml(tmp_path / "b.json")
    (tmp_path / "c.json").write_text("[1, 2")
    with pytest.raises(PhrasingError, match="cannot read it as JSON"):
        Phrasing.from_kitml(tmp_path / "c.json")
    with pytest.raises(FileNotFoundError, match="the real descriptions are not there"):
        load_phrasing(str(tmp_path / "missing.json"))


@pytest.mark.parametrize("verb, form", [
    ("walks", "walking"), ("sits", "sitting"), ("lies", "lying"), ("waves", "waving"),
    ("punches", "punching"), ("goes", "going"), ("boxes", "boxing"), ("claps", "clapping"),
    ("squats", "squatting"), ("rises", "rising"), ("stays", "staying"), ("sidesteps",
                                                                         "sidestepping"),
    ("ties", "tying"), ("carries", "carrying")])
def test_ing_forms(verb: str, form: str) -> None:
    assert ing(verb) == form


def test_progressive_of_every_engine_rewording() -> None:
    """Every clause the engine's rewordings of these captions start with becomes an English
    -ing form (checked against a list written out by hand, so a wrong rule shows)."""
    captions = ["a person walks forward, sits down on a chair and stands up.",
                "a person throws four punches.", "a person claps three times.",
                "a person waves the left hand and reaches up with the right hand.",
                "a person jogs forward.", "a person lies down on the floor and gets up.",
                "a person squats down, picks something up from the floor and stands back up.",
                "a person steps sideways to the left and turns around in place.",
                "a person jumps twice on the spot."]
    rng = np.random.default_rng(0)
    forms = set()
    for c in captions:
        _, clauses = split_clauses(c)
        for _ in range(20):
            words = progressive([reword(x, rng) for x in clauses])
            assert words[0].startswith("is ")
            forms |= {w.split()[0].rstrip(",") for w in [words[0][3:], *words[1:]]}
    english = {"walking", "moving", "taking", "sitting", "standing", "getting", "rising",
               "boxing", "punching", "jabbing", "throwing", "clapping", "waving", "reaching",
               "raising", "stretching", "jogging", "running", "going", "lying", "reclining",
               "laying", "squatting", "crouching", "doing", "picking", "lifting", "bending",
               "leaning", "stepping", "sidestepping", "shuffling", "turning", "pivoting",
               "jumping", "leaping", "hopping", "is"}
    assert forms <= english, sorted(forms - english)
    assert len(forms) >= 20


def test_progressive_turns_the_verb_after_an_inner_and_too() -> None:
    assert progressive(["hops twice and turns left", "walks forward and turns to the left"]) \
        == ["is hopping twice and turning left", "walking forward and turning to the left"]


def test_bad_shares_and_a_file_too_thin_to_measure_are_named(tmp_path: Path) -> None:
    with pytest.raises(PhrasingError, match="Phrasing.joins: expected"):
        Phrasing((("a person", 1.0),), 0.2, (("or", 1.0),), 1)
    with pytest.raises(PhrasingError, match="Phrasing.subjects: expected"):
        Phrasing((("a person", 0.0),), 0.2, (("and", 1.0),), 1)
    with pytest.raises(PhrasingError, match="progressive=1.5"):
        Phrasing((("a person", 1.0),), 1.5, (("and", 1.0),), 1)
    (tmp_path / "thin.json").write_text(json.dumps({"1": {"annotations": [{"text": "x"}]}}))
    with pytest.raises(PhrasingError, match=r"thin.json: 1 description\(s\)"):
        Phrasing.from_kitml(tmp_path / "thin.json")


def test_real_paraphrases_keep_the_facts() -> None:
    phrasing = Phrasing.from_texts(TEXTS)
    caption = "a person walks forward slowly, claps three times and waves the left hand."
    out = real_paraphrases(caption, np.random.default_rng(1), 3, phrasing)
    assert len(out) == 3 and caption not in out and len(set(out)) == 3
    for text in out:
        assert "three times" in text and "left" in text and text.endswith(".")
        assert text.split(" ")[0] in ("a", "someone")
    # draws follow the shares: a phrasing that is always progressive writes only "is ...ing"
    always = Phrasing((("someone", 1.0),), 1.0, (("then", 1.0),), 1)
    for text in real_paraphrases(caption, np.random.default_rng(2), 3, always):
        assert re.match(r"someone is \w+ing ", text) and ", then " in text


@pytest.mark.skipif(not KITML.is_file(), reason="../shared/data/text is absent: the real "
                    "KIT-ML descriptions are needed for this test")
def test_the_real_descriptions() -> None:
    p = load_phrasing(str(KITML))
    assert p.sentences == 12164
    subjects = dict(p.subjects)
    assert sum(subjects.values()) == pytest.approx(1.0)
    assert subjects["a person"] > 0.6 and subjects["a human"] > subjects["someone"]
    assert 0.1 < p.progressive < 0.2  # 1664 of 10862 (measured)
    assert dict(p.joins)["and"] > 0.6
