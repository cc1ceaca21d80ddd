"""The everyday prompt suite: facts measured on real CMU takes say what the takes do, checks
parse and fail clearly, the shipped suite is the size the issue asks for, and a run with a
small generator writes a table whose figures are the checks of its own facts."""

from __future__ import annotations

import json

import numpy as np
import pytest

from msq.eval.prompt_measures import measure
from msq.eval.prompts import Check, PromptsEvalConfig, load_suite, render_markdown, score_category


def _take(cmu_dir, name: str, stop: int | None = None) -> np.ndarray:
    from msq.io import load_bvh

    return load_bvh(cmu_dir / f"{name}.bvh").resample(20).joints[:stop].astype(np.float64)


def test_facts_of_real_takes(cmu_dir):
    walk = measure(_take(cmu_dir, "131_01"), 20.0)              # start, walk, stop
    assert walk["forward_m"] > 2.0 and walk["path_m"] > walk["displacement_m"] > 2.0
    assert walk["net_turn_deg"] < 30 and walk["airborne_frames"] < 10
    hops = measure(_take(cmu_dir, "01_01", 200), 20.0)          # hops forward, both feet
    assert hops["airborne_frames"] >= 15 and hops["forward_m"] > 1.0
    rise = measure(_take(cmu_dir, "140_09"), 20.0)              # lying on the back, gets up
    assert rise["pelvis_start_m"] < 0.2 and rise["pelvis_gain_m"] > 0.5
    seated = measure(_take(cmu_dir, "74_12"), 20.0)             # seated throughout
    assert seated["displacement_m"] < 0.1 and 0.3 < seated["pelvis_max_m"] < 0.6
    assert hops["duration_s"] == pytest.approx(10.0)


def test_turning_and_backwards_are_measured(cmu_dir):
    walk = _take(cmu_dir, "131_01")
    back = walk[::-1]                    # the same take played backwards: walks backwards
    assert measure(back, 20.0)["forward_m"] < -2.0
    c, s = np.cos(np.linspace(0, np.pi, len(walk))), np.sin(np.linspace(0, np.pi, len(walk)))
    rel = walk - walk[:, :1]
    turned = np.stack([c[:, None] * rel[..., 0] - s[:, None] * rel[..., 1],
                       s[:, None] * rel[..., 0] + c[:, None] * rel[..., 1], rel[..., 2]], -1)
    turned += walk[:, :1] * np.array([0, 0, 1.0])               # on the spot, turning 180
    facts = measure(turned, 20.0)
    assert 150 < facts["net_turn_deg"] <= 180 and facts["displacement_m"] < 0.05


def test_checks_parse_and_say_what_is_wrong():
    c = Check.parse("forward_m >= 1.0", "here")
    assert c.passes({"forward_m": 1.0}) and not c.passes({"forward_m": 0.99})
    assert str(c) == "forward_m >= 1"
    with pytest.raises(ValueError, match="unknown fact 'speed'"):
        Check.parse("speed > 1", "here")
    with pytest.raises(ValueError, match="expected 'fact op number'"):
        Check.parse("forward_m == 1", "here")


def test_shipped_suite_has_the_asked_size():
    suite = load_suite("everyday")
    assert len(suite) >= 10 and sum(len(b["prompts"]) for b in suite.values()) >= 40


@pytest.mark.parametrize("text, message", [
    ("categories:\n  walk:\n    checks: ['path_m >= 1']\n    prompts: ['  ']\n",
     "prompt 0 is empty"),
    ("categories:\n  walk:\n    prompts: ['a person walks']\n", "'checks:' and 'prompts:'"),
    ("categories:\n  walk:\n    checks: ['path_m >= 1']\n    prompts: walk\n",
     "prompts must be a list of strings"),
    ("categories: [\n", "not valid YAML"),
])
def test_bad_suites_are_refused(tmp_path, text, message):
    p = tmp_path / "s.yaml"
    p.write_text(text)
    with pytest.raises(ValueError, match=message):
        load_suite(p)


def test_suites_are_found_by_name():
    with pytest.raises(FileNotFoundError, match="suite=nope"):
        load_suite("nope")
    assert load_suite("everyday.yaml").keys() == load_suite("everyday").keys()


def test_score_counts_pairs_and_whole_samples():
    checks = [Check.parse("path_m >= 1", "x"), Check.parse("turn_deg <= 90", "x")]
    facts = [[{"path_m": 2, "turn_deg": 10}, {"path_m": 0.5, "turn_deg": 10}],
             [{"path_m": 3, "turn_deg": 200}]]
    got = score_category(checks, facts)
    assert got["checks_passed"] == 4 and got["checks_total"] == 6
    assert got["samples_passed"] == 1 and got["samples_total"] == 3
    assert got["per_check"] == {"path_m >= 1": 2, "turn_deg <= 90": 2}


def test_a_run_writes_its_own_facts(tmp_path, monkeypatch):
    """End to end with a small random bundle: every pass in the table is a check of a fact in
    the JSON; an empty prompt in the suite fails before any model is loaded."""
    from msq.eval import prompts as P
    from tests.msq.tasks_helpers import tiny_generator

    suite = tmp_path / "s.yaml"
    suite.write_text("categories:\n  walk:\n    checks: ['path_m >= 0.0001', 'duration_s <= 2']"
                     "\n    prompts: ['a person walks', 'someone walks forward']\n"
                     "  still:\n    checks: ['displacement_m <= 100']\n"
                     "    prompts: ['a person stands']\n")
    gen = tiny_generator()
    monkeypatch.setattr("msq.transformer_io.load_generator", lambda path: gen)
    cfg = PromptsEvalConfig(suite=str(suite), samples=2, length=32, out=str(tmp_path / "p"),
                            steps=2)
    payload = P.run(cfg, command="test")
    data = json.loads((tmp_path / "p.json").read_text())
    walk = data["categories"]["walk"]
    for p in walk["prompts"]:
        assert len(p["facts"]) == 2
        for f, ok in zip(p["facts"], p["passed"], strict=True):
            assert ok == [f["path_m"] >= 0.0001, f["duration_s"] <= 2]
            assert f["duration_s"] == pytest.approx(32 / 20)
    assert data["categories"]["still"]["checks_passed"] == 2
    assert "| **overall** | 3 |" in render_markdown(payload)
    suite.write_text("categories:\n  walk:\n    checks: ['path_m >= 1']\n    prompts: ['']\n")
    monkeypatch.setattr("msq.transformer_io.load_generator",
                        lambda path: pytest.fail("the model was loaded"))
    with pytest.raises(ValueError, match="prompt 0 is empty"):
        P.main([f"suite={suite}", f"out={tmp_path / 'q'}"])
    suite.write_text("categories:\n  walk:\n    checks: ['path_m >= 1']\n    prompts: ['a']\n")
    (tmp_path / "file").write_text("")
    from msq_hsi.atomic import OutputError

    with pytest.raises(OutputError, match="is a file, not a folder"):
        P.main([f"suite={suite}", f"out={tmp_path / 'file' / 'q'}"])
    with pytest.raises(ValueError, match="length=1000 frames"):
        P.main([f"suite={suite}", "length=1000", f"out={tmp_path / 'q'}"])
