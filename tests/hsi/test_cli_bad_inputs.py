"""Bad inputs to every `hsi` verb, in-process: each is refused with exit code 1 and one line that
says what was wrong (no traceback), and leaves nothing behind: no output folder or file, no
half-written `.part` file, no manifest of a dataset that was never started."""

from __future__ import annotations

import json

import numpy as np
import pytest

import hsi.generators
from hsi.cli import main
from msq_hsi.paths import CHECKOUT
from tests.msq.tasks_helpers import walk_motion


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    d = tmp_path_factory.mktemp("bad inputs (hsi)")
    walk_motion(40, fps=30.0).save(d / "walk.npz")
    (d / "text.npz").write_text("not a zip")
    (d / "blocker").write_text("a file where a folder should be")
    (d / "bad.scene.npz").write_text("nope")
    (d / "layout.json").write_text(json.dumps({"room": {}, "objects": "x"}))
    (d / "broken.json").write_text("{")
    (d / "notes.txt").write_text("x")
    (d / "empty folder").mkdir()
    manifest = d / "corrupt synth"
    manifest.mkdir()
    (manifest / "manifest.json").write_text("{not json")
    (d / "garbage.bvh").write_text("hello world\n")
    (d / "folder.npz").mkdir()   # a folder where a file name is expected
    tables = d / "corrupt_eval"
    tables.mkdir()
    (tables / "settings.json").write_text("{")
    (tables / "table.json").write_text("{bad")
    crops = d / "text crops"
    crops.mkdir()
    (crops / "a.npz").write_text("not a crop")
    return d


@pytest.fixture
def no_generation(monkeypatch):
    """Generating motion is a test failure: the error had to come first."""
    def refuse(*args, **kwargs):
        raise AssertionError("motion was generated before the bad input was refused")

    monkeypatch.setattr(hsi.generators, "load_bundle", refuse)
    monkeypatch.setattr("hsi.pipeline.generate", refuse)


TOKENIZER = CHECKOUT / "checkpoints" / "msq-h3d263"
EVH = ["cases=2", "progress=false", "retrieval=false", "worst=0", "out={OUT}/e"]
M = "motion={IN}/walk.npz"
ROOM = "scene=demo:living_room"
SY = ["n_scenes=1", "per_scene=1", "progress=false", "workers=1", "out={OUT}/s"]
CASES = [
    # -- the list
    (["render", M, "scene=demo:kitchen", "out={OUT}/r.mp4"],
     "unknown demo scene 'demo:kitchen'; the demo rooms are demo:living_room, demo:bedroom, "
     "demo:office"),
    (["score", M, "scene=demo:kitchen"], "unknown demo scene 'demo:kitchen'"),
    (["demo", "room=demo:kitchen", "out={OUT}/d"], "unknown demo scene 'demo:kitchen'"),
    (["generate", "scene=demo:kitchen", "out={OUT}/g"], "unknown demo scene 'demo:kitchen'"),
    (["synth", *SY, "n_scenes=0"], "n_scenes=0: expected at least 1 (0 would make a dataset"),
    (["synth", *SY, "out={IN}/blocker/s"],
     "cannot write into {IN}/blocker/s: {IN}/blocker is a file, not a folder"),
    (["score", M, ROOM, "json={IN}/blocker/s.json"],
     "cannot write json={IN}/blocker/s.json: {IN}/blocker is a file, not a folder"),
    (["render", M, ROOM, "camera=pose", "eye=[0,0,2]", "out={OUT}/r.mp4"],
     "camera=pose needs pose= (16 numbers, camera-to-world) or both eye=[x,y,z] and "
     "look_at=[x,y,z]"),
    (["render", M, ROOM, "camera=pose", "eye=[1,1,1]", "look_at=[1,1,1]", "out={OUT}/r.mp4"],
     "camera eye and look_at coincide"),
    (["render", "motion={IN}/text.npz", ROOM, "out={OUT}/r.mp4"],
     "{IN}/text.npz: not an NPZ (zip) file; expected a Motion NPZ"),
    # -- hsi generate: scenes, sentences, starts, plugins, numbers, outputs
    (["generate", "scene={IN}/absent.ply", "out={OUT}/g"], "scene not found: {IN}/absent.ply"),
    (["generate", "scene={IN}/notes.txt", "out={OUT}/g"], "unknown scene format '.txt'"),
    (["generate", "scene={IN}/bad.scene.npz", "out={OUT}/g"],
     "{IN}/bad.scene.npz: not an NPZ (zip) file; expected a scene file"),
    (["generate", "scene={IN}/layout.json", "out={OUT}/g"], "{IN}/layout.json: layout"),
    (["generate", "scene={IN}/broken.json", "out={OUT}/g"],
     "{IN}/broken.json: layout: not valid JSON"),
    (["generate", "scene={IN}/empty folder", "out={OUT}/g"], "not a ScanNet scene folder"),
    (["generate", "text=go to the piano", "out={OUT}/g"],
     "names no object of scene 'demo:living_room'"),
    (["generate", "text=sit on the chair", "out={OUT}/g"], "matches 4 objects: 7 (chair"),
    (["generate", "text=lie on the stool", "out={OUT}/g"], "no surface to lie on"),
    (["generate", "text=", "out={OUT}/g"], "text= is empty"),
    (["generate", "start=[-1.2,-2.03]", "out={OUT}/g"], "is not free floor"),
    (["generate", "start=[50,50]", "out={OUT}/g"], "the start (50.00, 50.00) is not free floor"),
    (["generate", "start=[1]", "out={OUT}/g"], "start=[1.0]: expected [x, y] in metres"),
    (["generate", "start=[a,b]", "out={OUT}/g"],
     "start=[a,b]: expected a value of type list[float] | None"),
    (["generate", "generator=gan", "out={OUT}/g"], "unknown generator plugin 'gan'"),
    (["generate", "planner=rrt", "out={OUT}/g"], "unknown planner plugin 'rrt'"),
    (["generate", "hooks=[rank]", "out={OUT}/g"], "unknown sampler_hook plugin 'rank'"),
    (["generate", "loader=e57", "out={OUT}/g"], "unknown scene_loader plugin 'e57'"),
    (["generate", "exporters=[fbx]", "out={OUT}/g"], "unknown exporter plugin 'fbx'"),
    (["generate", "scorer=nope", "out={OUT}/g"], "unknown scorer plugin 'nope'"),
    (["generate", "hook_options={rerank: {n: 4}}", "out={OUT}/g"],
     "hook_options for ['rerank'], which hooks= does not name"),
    (["generate", "hooks=[rerank]", "hook_options={rerank: {colour: 1}}", "out={OUT}/g"],
     "the rerank hook does not take these options"),
    (["generate", "hooks=[rerank]", "hook_options={rerank: {n: 0}}", "out={OUT}/g"],
     "rerank n=0: expected at least 1"),
    (["generate", "planner_options={colour: 1}", "out={OUT}/g"], "astar planner:"),
    (["generate", "scene_options={colour: 1}", "out={OUT}/g"],
     "demo_scene does not take the option(s) ['colour']"),
    (["generate", "num=0", "out={OUT}/g"], "num=0: expected at least 1 motion"),
    (["generate", "num=many", "out={OUT}/g"], "num=many: expected a value of type int"),
    (["generate", "seed=abc", "out={OUT}/g"], "seed=abc: expected a value of type int"),
    (["generate", "fps=0", "out={OUT}/g"], "fps=0.0: expected a positive number"),
    (["generate", "points=0", "out={OUT}/g"], "points=0: expected a positive number"),
    (["generate", "temperature=-1", "out={OUT}/g"], "temperature=-1: expected a number >= 0"),
    (["generate", "steps=0", "out={OUT}/g"], "steps=0: expected at least 1"),
    (["generate", "precision=fp16", "out={OUT}/g"], "precision='fp16': expected one of"),
    (["generate", "root=pelvis", "out={OUT}/g"], "root='pelvis': expected one of"),
    (["generate", "target=999", "out={OUT}/g"], "target=999: no such object"),
    (["generate", "txt=sit", "out={OUT}/g"], "unknown key txt=; did you mean text=?"),
    (["generate", "out={IN}/blocker/g"],
     "cannot write into out={IN}/blocker/g: {IN}/blocker is a file, not a folder"),
    (["generate", "out={IN}/walk.npz"], "{IN}/walk.npz is a file, not a folder"),
    # -- hsi demo
    (["demo", "camera=fisheye", "out={OUT}/d"], "camera='fisheye': expected one of"),
    (["demo", "width=0", "out={OUT}/d"], "render resolution must be positive, got 0x480"),
    (["demo", "take={IN}/absent.bvh", "out={OUT}/d"], "take={IN}/absent.bvh: no such motion"),
    (["demo", "generator=gan", "out={OUT}/d"], "unknown generator plugin 'gan'"),
    (["demo", "start=[100,100]", "out={OUT}/d"], "the start (100.00, 100.00) is not free floor"),
    (["demo", "out={IN}/blocker/d"], "{IN}/blocker is a file, not a folder"),
    # -- hsi score
    (["score", ROOM], "hsi score needs motion=..."),
    (["score", "motion={IN}/absent.npz", ROOM], "motion file not found: {IN}/absent.npz"),
    (["score", "motion={IN}/text.npz", ROOM], "not an NPZ (zip) file"),
    (["score", M, ROOM, "target=piano"], "target='piano': no instance with that label"),
    (["score", M, ROOM, "target=chair"], "target='chair' is ambiguous (7 instances)"),
    (["score", M, ROOM, "target=999"], "has no instance 999"),
    (["score", M, ROOM, "scorer=nope"], "unknown scorer plugin 'nope'"),
    (["score", M, ROOM, "num_points=0"], "num_points=0: expected at least 1"),
    (["score", M, ROOM, "contact_threshold=-1"], "contact_threshold must be a finite number"),
    (["score", M, ROOM, "json={OUT}/s.txt"], "expected a file name ending in .json"),
    (["score", M, "scene={IN}/bad.scene.npz"], "not an NPZ (zip) file; expected a scene file"),
    # -- hsi render
    (["render", ROOM, "out={OUT}/r.mp4"], "hsi render needs motion=..."),
    (["render", M, "scene={IN}/absent.glb", "out={OUT}/r.mp4"], "scene not found"),
    (["render", M, ROOM, "camera=fisheye", "out={OUT}/r.mp4"], "unknown camera 'fisheye'"),
    (["render", M, ROOM, "width=0", "out={OUT}/r.mp4"], "render resolution must be positive"),
    (["render", M, ROOM, "backend=vulkan", "out={OUT}/r.mp4"], "backend must be auto"),
    (["render", M, ROOM, "target=piano", "out={OUT}/r.mp4"], "no object labelled 'piano'"),
    (["render", M, ROOM, "out={OUT}/r.avi"], "unsupported output '.avi'"),
    (["render", M, ROOM, "out={IN}/blocker/r.mp4"], "{IN}/blocker is a file, not a folder"),
    (["render", M, ROOM, "out={OUT}/r.mp4", "sheet={OUT}/s.jpg"],
     "sheet={OUT}/s.jpg: a contact sheet is written as .png"),
    (["render", M, ROOM, "out={OUT}/r.mp4", "gt={IN}/absent.npz"], "motion file not found"),
    (["render", M, ROOM, "camera=pose", "pose=[1,2,3]", "out={OUT}/r.mp4"],
     "a camera pose is a 4x4 matrix (16 numbers)"),
    (["render", M, ROOM, "colour=red", "out={OUT}/r.mp4"],
     "unknown key render.colour=; did you mean render.colours=?"),
    # -- hsi synth
    (["synth", *SY, "per_scene=0"], "per_scene=0: expected at least 1"),
    (["synth", *SY, "actions=[fly]"], "actions: unknown ['fly']"),
    (["synth", *SY, "weights=[1]"], "weights: one non-negative weight per action"),
    (["synth", *SY, "split=[0.5,0.5]"], "split: [train, val, test] in tenths summing to 1"),
    (["synth", *SY, "workers=0"], "workers=0: expected at least 1"),
    (["synth", *SY, "preset=huge"], "preset=huge: no configs/synth/huge.yaml; presets:"),
    (["synth", *SY, "align.bogus=1"], "align: unknown align config keys ['bogus']"),
    (["synth", *SY, "generator={room_types: [kitchen]}"],
     "generator: scene generator: unknown room type 'kitchen'"),
    (["synth", *SY, "generator={colour: 1}"], "generator: scene generator: unknown keys"),
    (["synth", *SY, "walk_length=[3,1]"], "walk_length=[3.0, 1.0]: expected [shortest, longest]"),
    (["synth", *SY, "scenes=3"], "unknown key synth.scenes=; did you mean synth.n_scenes=?"),
    # -- round 2: hsi affordance names its own key, refuses a folder before the model runs
    (["affordance", "checkpoint={IN}/absent", "out={OUT}/m.npz"],
     "checkpoint={IN}/absent: no stage-1 model there"),
    (["affordance", "checkpoint={IN}/absent", "out={IN}/folder.npz"],
     "out={IN}/folder.npz is a folder; expected a file name"),
    # another model's folder as the generator bundle (was "[Errno 2] No such file ...")
    (["generate", f"checkpoint={TOKENIZER}", "affordance=none", "out={OUT}/g"],
     "this folder is 'msq-tokenizer', not a generator bundle"),
    (["demo", f"tasks_checkpoint={TOKENIZER}", "affordance=none", "out={OUT}/d"],
     f"tasks_checkpoint={TOKENIZER}: this folder is 'msq-tokenizer', not a generator bundle"),
    (["demo", "tasks_checkpoint={IN}/absent", "affordance=none", "out={OUT}/d"],
     "tasks_checkpoint={IN}/absent: no generator bundle there"),
    # garbage successes: no exporter wrote no motion; a 2-number colour rendered
    (["generate", "exporters=[]", "affordance=none", "out={OUT}/g"],
     "exporters=[]: expected at least one exporter"),
    (["render", M, ROOM, "colours.body=[1,0]", "out={OUT}/r.mp4"],
     "colours.body=[1.0, 0.0]: expected [r, g, b] in [0, 1]"),
    (["render", M, ROOM, "colours.target_strength=2", "out={OUT}/r.mp4"],
     "colours.target_strength=2.0: expected a share in [0, 1]"),
    # hsi demo: said before the scene stage runs and writes (were after it, or skipped)
    (["demo", "tasks.steps=0", "affordance=none", "out={OUT}/d"],
     "tasks.steps=0: expected at least 1"),
    (["demo", "tasks.inpaint_modes=[middle]", "affordance=none", "out={OUT}/d"],
     "tasks.inpaint_modes=['middle']: unknown ['middle']"),
    (["demo", "data_root={IN}/absent", "affordance=none", "out={OUT}/d"],
     "data_root={IN}/absent: no such folder"),
    (["demo", "take={IN}/garbage.bvh", "affordance=none", "out={OUT}/d"],
     "{IN}/garbage.bvh: no MOTION section"),
    # hsi evaluate: nothing made before the data, the evaluator and the values are checked
    (["evaluate", *EVH, "data={IN}/notes.txt"],
     "data={IN}/notes.txt is a file; expected a dataset folder"),
    (["evaluate", *EVH, "data={IN}/absent"], "data={IN}/absent: no such folder"),
    (["evaluate", *EVH, "data={IN}/empty folder", "retrieval=true", "evaluator={IN}/absent"],
     "evaluator={IN}/absent: no config.json there; expected a text-motion evaluator"),
    (["evaluate", *EVH, "worst=-1"], "worst=-1: expected >= 0 cases"),
    (["evaluate", *EVH, "apd_cases=1", "apd_samples=1"],
     "apd_samples=1: expected at least 2 samples per case for APD"),
    (["evaluate", "merge", "inputs=['{IN}/absent']", "out={OUT}/m"],
     "{IN}/absent: no settings.json"),
    (["evaluate", "merge", "inputs=['{IN}/corrupt_eval']", "out={OUT}/m"],
     "inputs= {IN}/corrupt_eval/settings.json: not a readable JSON file"),
    (["evaluate", "merge", "inputs=['{IN}/corrupt_eval']", "worst=-1", "out={OUT}/m"],
     "worst=-1: expected >= 0"),
    (["evaluate", "compare", "a={IN}/corrupt_eval", "b={IN}/corrupt_eval"],
     "a= {IN}/corrupt_eval/table.json: not a readable JSON file"),
]


@pytest.mark.parametrize("argv, message", CASES,
                         ids=[f"{a[0]}-{i}" for i, (a, _) in enumerate(CASES)])
def test_refused_in_one_line_leaving_nothing(argv, message, inputs, tmp_path, capsys,
                                             no_generation) -> None:
    out = tmp_path / "out (1)"
    out.mkdir()
    before = {p.relative_to(inputs) for p in inputs.rglob("*")}
    argv = [a.replace("{IN}", str(inputs)).replace("{OUT}", str(out)) for a in argv]
    message = message.replace("{IN}", str(inputs)).replace("{OUT}", str(out))
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err, err
    assert len(err.strip().splitlines()) == 1 and err.startswith(f"hsi {argv[0]}: error: ")
    assert sorted(p.name for p in out.rglob("*")) == []
    assert {p.relative_to(inputs) for p in inputs.rglob("*")} == before


def test_a_corrupt_synth_manifest_is_named(inputs, capsys) -> None:
    folder = inputs / "corrupt synth"
    assert main(["synth", "n_scenes=1", "per_scene=1", "progress=false", "workers=1",
                 f"out={folder}"]) == 1
    err = capsys.readouterr().err
    assert f"{folder / 'manifest.json'}: not a readable manifest" in err
    assert "overwrite=true" in err and "Traceback" not in err
    assert sorted(p.name for p in folder.iterdir()) == ["manifest.json"]


def test_free_text_is_said_to_be_free(tmp_path, capsys) -> None:
    """A sentence that names no object and no action of the scene is not an error: it is
    generated as free text, and the printed understanding says so."""
    out = tmp_path / "free"
    assert main(["generate", "text=dance like nobody is watching", "exporters=[npz]",
                 "start=[2.2,-1.4]", f"out={out}"]) == 0
    said = capsys.readouterr().out
    assert "no object of the scene named: free text" in said
    assert json.loads((out / "summary.json").read_text())["understood"]["action"] == "free"
    assert np.isfinite(json.loads((out / "scores.json").read_text())["motions"][0]["contact"])


# `python -m MODULE` entries (stage 1): main_module gives them the verbs' one-line errors
MODULES = [
    ("affordance.train", ["data={IN}/absent", "steps=2"],
     "data={IN}/absent: no such folder (build cached crops"),
    ("affordance.train", ["data={IN}/text crops", "heldout=null"],
     "{IN}/text crops/a.npz: not an NPZ (zip) file; expected a cached crop"),
    ("affordance.train", ["data={IN}/text crops", "rewrite_share=2"],
     "rewrite_share=2.0: expected a share in [0, 1]"),
    ("affordance.train", ["data={IN}/text crops", "betas=[0.9]"], "unknown key betas="),
    ("affordance.evaluate", ["data={IN}/text crops", "limit=0", "out={OUT}/e"],
     "limit=0: expected at least 1 crop"),
    ("affordance.evaluate", ["data={IN}/text crops", "batch_size=0", "out={OUT}/e"],
     "batch_size=0: expected at least 1 crop"),
    ("affordance.evaluate", ["data={IN}/notes.txt", "out={OUT}/e"],
     "data={IN}/notes.txt is a file; expected a folder of cached crops"),
    ("hsi.synth.crops", ["dataset={IN}/absent", "out={OUT}/c"],
     "dataset={IN}/absent: no such folder"),
    ("hsi.synth.crops", ["dataset={IN}/notes.txt", "out={OUT}/c"],
     "dataset={IN}/notes.txt: is a file"),
    # a folder that is no dataset: refused (by the dataset reader) before any crop folder
    ("hsi.synth.crops", ["dataset={IN}/empty folder", "out={OUT}/c"], "{IN}/empty folder"),
    ("hsi.synth.crops", ["dataset={IN}/empty folder", "limit=0", "out={OUT}/c"],
     "limit=0: expected at least 1 sample per split"),
    ("hsi.synth.crops", ["dataset={IN}/empty folder", "out={IN}/blocker/c"],
     "{IN}/blocker is a file, not a folder"),
]


@pytest.mark.parametrize("module, argv, message", MODULES,
                         ids=[f"{m}-{i}" for i, (m, _, _) in enumerate(MODULES)])
def test_module_entries_refuse_in_one_line(module, argv, message, inputs, tmp_path,
                                           capsys) -> None:
    import importlib

    from msq.verbs import main_module

    out = tmp_path / "out (1)"
    out.mkdir()
    before = {p.relative_to(inputs) for p in inputs.rglob("*")}
    argv = [a.replace("{IN}", str(inputs)).replace("{OUT}", str(out)) for a in argv]
    message = message.replace("{IN}", str(inputs)).replace("{OUT}", str(out))
    prog = f"python -m {module}"
    assert main_module(prog, importlib.import_module(module).main, argv) == 1
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err, err
    assert len(err.strip().splitlines()) == 1 and err.startswith(f"{prog}: error: ")
    assert sorted(p.name for p in out.rglob("*")) == []
    assert {p.relative_to(inputs) for p in inputs.rglob("*")} == before
