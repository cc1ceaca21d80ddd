"""`hsi generate` as a user meets it: the printed understanding, the files, and the settings
that fail in one line before any work."""

from __future__ import annotations

import json

import pytest

from hsi.cli import main


def test_generate_prints_what_it_understood_and_writes(tmp_path, capsys):
    out = tmp_path / "sofa out (1)"
    assert main(["generate", "scene=demo:living_room", "text=sit on the couch, please",
                 "start=[2.2,-1.4]", f"out={out}", "exporters=[npz,bvh]"]) == 0
    said = capsys.readouterr().out
    assert "understood: sit -> sofa (instance 2)" in said and "motion 0: goal distance" in said
    summary = json.loads((out / "summary.json").read_text())
    assert summary["understood"]["text"] == "sit on the couch, please"
    assert sorted(p.name for p in out.iterdir()) == summary["files"]
    assert "motion.glb" not in summary["files"]


@pytest.mark.parametrize("args, message", [
    (["generator=gan"], "unknown generator plugin 'gan'; available: control"),
    (["planner=rrt"], "unknown planner plugin 'rrt'; available: astar"),
    (["hooks=[rank]"],
     "unknown sampler_hook plugin 'rank'; available: footclean, rerank, resample"),
    (["loader=e57"], "unknown scene_loader plugin 'e57'; available: auto, demo, layout, mesh"),
    (["exporters=[fbx]"], "unknown exporter plugin 'fbx'"),
    (["hook_options={rerank: {n: 4}}"], "hook_options for ['rerank'], which hooks= does not name"),
    (["num=0"], "num=0: expected at least 1 motion"),
])
def test_bad_settings_fail_in_one_line(tmp_path, capsys, args, message):
    assert main(["generate", f"out={tmp_path / 'o'}", *args]) == 1
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_unwritable_output_fails_before_any_work(tmp_path, capsys, monkeypatch):
    import hsi.pipeline

    blocker = tmp_path / "file"
    blocker.write_text("x")

    def never(*a, **k):
        raise AssertionError("the scene was loaded before the output folder was checked")

    monkeypatch.setattr(hsi.pipeline, "load_scene", never)
    assert main(["generate", f"out={blocker / 'out'}"]) == 1
    err = capsys.readouterr().err
    assert f"{blocker} is a file, not a folder" in err and "Traceback" not in err


def test_sentences_the_scene_cannot_serve(tmp_path, capsys):
    for text, message in [("go to the piano", "names no object of scene 'demo:living_room'"),
                          ("sit on the chair", "matches 4 objects: 7 (chair"),
                          ("lie on the stool", "no surface to lie on")]:
        assert main(["generate", f"text={text}", f"out={tmp_path / 'o'}"]) == 1
        assert message in capsys.readouterr().err
    assert main(["generate", "text=walk to the bookshelf", "start=[0.0,-2.2]",
                 f"out={tmp_path / 'o'}"]) == 1
    assert "start (0.00, -2.20) is not free floor" in capsys.readouterr().err
    assert not list((tmp_path / "o").glob("*.npz"))
