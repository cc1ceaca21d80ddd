"""hsi evaluate on a small `hsi synth` set: the table's figures come from the cases; a run
killed mid-way and resumed, a sharded run merged, and a run on a local Ray all give the table
of one uninterrupted run; bad inputs are clear errors or counted failed cases."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from hsi.evaluate.cmd import CompareConfig, MergeConfig, compare, evaluate, merge
from hsi.evaluate.run import EvaluateConfig, read_records

SETTINGS = dict(split="all", cases=6, samples=1, retrieval=False, worst=0, progress=False,
                apd_cases=0, pipeline={"steps": 3})


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    from hsi.synth.dataset import small_dataset

    return small_dataset(tmp_path_factory.mktemp("synth") / "d", seed=3, n_scenes=2,
                         per_scene=3, workers=1)


def _figures(tab: dict) -> dict:
    """The table without wall times (the only figures that depend on the machine's load),
    NaN (a figure with no value, e.g. APD when no case drew samples for it) as None so that
    equal tables compare equal."""
    def strip(x):
        if isinstance(x, dict):
            return {k: strip(v) for k, v in x.items() if not k.startswith("wall_s")}
        if isinstance(x, float) and math.isnan(x):
            return None
        return x
    return strip(tab)


def _run(data: Path, out: Path, **kw) -> dict:
    return evaluate(EvaluateConfig(data=str(data), out=str(out), **{**SETTINGS, **kw}))


@pytest.fixture(scope="module")
def whole(data, tmp_path_factory):
    out = tmp_path_factory.mktemp("eval") / "whole"
    return out, _run(data, out)


def test_table_is_computed_from_the_cases(whole):
    out, tab = whole
    recs = read_records(out / "cases.jsonl")
    gen = [r for r in recs if r["row"] == "control"]
    real = [r for r in recs if r["row"] == "real"]
    assert len(real) == 6 and len(gen) == 6
    row = tab["rows"]["control"]["all"]
    assert row["cases"] == 6
    ok = [r for r in gen if r["ok"]]
    assert row["motions"] == len(ok) >= 4
    assert row["goal_distance"] == pytest.approx(np.mean([r["goal_distance"] for r in ok]))
    assert 0.0 <= row["non_collision"] <= 1.0
    # ground truth walks to its own target: it ends nearer than the 0.5 m of a walk-to hit
    assert tab["rows"]["Real"]["all"]["goal_distance"] < 0.5
    for name in ("table.md", "table.json", "settings.json", "plots/goal_distance.png",
                 "plots/goal_distance_hist.png", "plots/per_action.png"):
        assert (out / name).is_file(), name
    assert "| control |" in (out / "table.md").read_text()
    assert len(list((out / "motions").glob("control_r0_*.npz"))) == len(ok)


def test_killed_run_resumes_to_the_same_table(data, whole, tmp_path):
    out, tab = whole
    cut = tmp_path / "cut"
    shutil.copytree(out, cut)
    lines = (cut / "cases.jsonl").read_text().splitlines(keepends=True)
    # keep two whole cases, the first line of a third, and a torn half line: a kill mid-write
    ends = [i for i, ln in enumerate(lines) if json.loads(ln).get("end")]
    keep = lines[:ends[1] + 1] + lines[ends[1] + 1:ends[1] + 2]
    (cut / "cases.jsonl").write_text("".join(keep) + lines[ends[2]][:25])
    for name in ("table.json", "table.md"):
        (cut / name).unlink()
    again = _run(data, cut)
    assert _figures(again) == _figures(tab)
    assert len(read_records(cut / "cases.jsonl")) == len(read_records(out / "cases.jsonl"))


def test_shards_merge_to_the_same_table(data, whole, tmp_path):
    _, tab = whole
    parts = [tmp_path / f"s{i}" for i in range(2)]
    for i, part in enumerate(parts):
        _run(data, part, shard=f"{i}/2")
    sizes = [len({r["case"] for r in read_records(p / "cases.jsonl")}) for p in parts]
    assert sizes == [3, 3]
    merged = merge(MergeConfig(inputs=[str(p) for p in parts], out=str(tmp_path / "m"),
                               worst=0))
    assert _figures(merged) == _figures(tab)


def test_compare_puts_two_tables_side_by_side(whole, tmp_path):
    out, tab = whole
    text = compare(CompareConfig(a=str(out), b=str(out), out=str(tmp_path / "c.md")))
    g = tab["rows"]["control"]["all"]["goal_distance"]
    assert f"| control | goal_distance | {g:.4f} | {g:.4f} | +0.0000 |" in text
    assert (tmp_path / "c.md").read_text() == text


def test_merge_refuses_other_settings(data, whole, tmp_path):
    out, _ = whole
    other = tmp_path / "other"
    _run(data, other, cases=2, shard="0/2")
    with pytest.raises(ValueError, match="cases"):
        merge(MergeConfig(inputs=[str(out), str(other)], out=str(tmp_path / "m"), worst=0))
    assert not (tmp_path / "m" / "table.json").exists()


def test_rerun_with_other_settings_is_refused(data, whole):
    out, _ = whole
    with pytest.raises(ValueError, match="protocol"):
        _run(data, out, protocol="humanise")


def test_missing_scene_is_a_counted_failed_case(data, tmp_path):
    broken = tmp_path / "d"
    shutil.copytree(data, broken)
    scene = sorted((broken / "scenes").iterdir())[0]
    shutil.rmtree(scene) if scene.is_dir() else scene.unlink()
    tab = _run(broken, tmp_path / "e")
    row = tab["rows"]["control"]["all"]
    assert row["cases"] == 6 and 1 <= row["failed"] <= 5
    assert any(scene.stem in k or "No such" in k or "not found" in k.lower()
               for k in row["failures"])


def test_unknown_format_names_the_known_ones(tmp_path):
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "readme.txt").write_text("not a dataset")
    with pytest.raises(ValueError, match="synth.*afford_motion.*humanise"):
        _run(tmp_path / "x", tmp_path / "o")
    assert not (tmp_path / "o" / "settings.json").exists()


def test_no_case_for_the_actions(data, tmp_path):
    from hsi.synth.humanise import SynthDataset

    have = {a.action for a in SynthDataset(data, "all").annotations}
    missing = [a for a in ("walk", "sit", "stand up", "lie") if a not in have]
    if not missing:
        pytest.skip("this small set has every action")
    with pytest.raises(ValueError, match="no case of the actions"):
        _run(data, tmp_path / "o", actions=missing)


def test_ray_address_that_does_not_answer(data, tmp_path):
    pytest.importorskip("ray")
    with pytest.raises(ValueError, match="no Ray cluster answers"):
        _run(data, tmp_path / "o", executor="ray", ray_address="127.0.0.1:1")
    assert not (tmp_path / "o").exists()          # refused before the output folder is made


def test_local_ray_gives_the_single_process_table(data, whole, tmp_path):
    ray = pytest.importorskip("ray")
    _, tab = whole
    try:
        got = _run(data, tmp_path / "r", executor="ray", workers=2)
    finally:
        ray.shutdown()
    assert _figures(got) == _figures(tab)


def test_apd_over_the_samples_of_the_first_cases(data, tmp_path):
    """apd_cases=1 apd_samples=3: the first case draws 3 motions, APD is their mean pairwise
    joint distance (non-zero: the samples differ), and only sample 0 is scored as the case."""
    from hsi.evaluate.figures import apd

    out = tmp_path / "apd"
    tab = _run(data, out, cases=2, apd_cases=1, apd_samples=3)
    gen = [r for r in read_records(out / "cases.jsonl") if r["row"] == "control" and r["ok"]]
    assert len(gen) == 2 and "apd" in gen[0] and "apd" not in gen[1]
    assert 0.01 < gen[0]["apd"] < 2.0
    assert tab["rows"]["control"]["all"]["apd"] == pytest.approx(gen[0]["apd"])
    assert apd([np.zeros((5, 22, 3))] * 2) == 0.0
