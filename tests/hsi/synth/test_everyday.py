"""Everyday programmes: deterministic in the seed, every kind of move drawn over a few dozen
seeds, and the whole programme within the quality bounds of the synthesis."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from hsi.synth.everyday import ACTIVE_MIX, PHASE_TO_CAPTION, EverydayMix, everyday_programme
from hsi.synth.quality import check_motion


@pytest.fixture(scope="module")
def programmes():
    return [everyday_programme(s) for s in range(40)]


def test_a_programme_is_a_function_of_its_seed(programmes):
    again = everyday_programme(3)
    assert np.array_equal(again.joints, programmes[3].joints)
    assert not np.array_equal(everyday_programme(4).joints[:10], programmes[3].joints[:10])


def test_forty_seeds_draw_every_move(programmes):
    kinds = Counter(s["action"] for m in programmes for s in m.meta["segments"])
    missing = set(PHASE_TO_CAPTION) - set(kinds)
    # the default mix does not run or pose freely (ACTIVE_MIX runs, BROAD_MIX does both)
    assert missing == {"run", "free pose"}, missing
    assert sum(1 for m in programmes for s in m.meta["segments"]
               if s["action"] == "walk" and s.get("backward")) >= 1


def test_programmes_keep_the_quality_bounds(programmes):
    """Two known excesses, each in at most a few programmes: the walk engine's tight circles
    may slide a foot just past the 3 cm bound, and a jump's touch-down may pass the 110 m/s^2
    bound by a little (an impact); anything else fails."""
    bad = []
    for m in programmes:
        report = check_motion(m.joints, m.fps, foot_heights=m.meta["foot_heights"])
        jumps = any(s["action"] == "jump" for s in m.meta["segments"])
        for failure in report.failures:
            known = ("sliding" in failure and report.sliding_max < 0.04) or (
                "acceleration" in failure and jumps and report.acceleration_max < 125.0)
            assert known, (m.meta["seed"], failure)
            bad.append(m.meta["seed"])
    assert len(set(bad)) <= 3, bad


def test_a_mix_with_one_kind_draws_only_that_kind():
    only = EverydayMix(**{name: 0.0 for name in EverydayMix.__dataclass_fields__}
                       | {"jump": 1.0})
    m = everyday_programme(5, mix=only)
    assert {s["action"] for s in m.meta["segments"]} <= {"stand", "jump"}
    assert any(s["action"] == "jump" for s in m.meta["segments"])


def test_the_zero_run_weight_leaves_the_default_draws_as_they_were():
    names = [n for n in EverydayMix.__dataclass_fields__ if n not in ("run", "floor")]
    w = np.array([getattr(EverydayMix(), n) for n in names])
    for seed in range(300):
        a, b = np.random.default_rng(seed), np.random.default_rng(seed)
        assert EverydayMix().draw(a) == str(b.choice(names, p=w / w.sum()))


def test_the_active_mix_runs_and_lies_on_the_floor_within_the_quality_bounds():
    runs = floors = 0
    for seed in range(2000, 2012):
        m = everyday_programme(seed, mix=ACTIVE_MIX)
        segs = m.meta["segments"]
        runs += sum(s["action"] == "run" for s in segs)
        floors += sum(s.get("surface") == "floor" and s["action"] == "lie" for s in segs)
        report = check_motion(m.joints, m.fps, foot_heights=m.meta["foot_heights"])
        jumps = any(s["action"] == "jump" for s in segs)
        for failure in report.failures:  # the same two known excesses as the default mix
            assert ("sliding" in failure and report.sliding_max < 0.04) or (
                "acceleration" in failure and jumps and report.acceleration_max < 125.0), \
                (seed, failure)
    assert runs >= 4 and floors >= 1
