"""`hsi synth`: layout, splits by scene, byte determinism across worker counts, resume."""

from __future__ import annotations

import csv
import json
import shutil
import zipfile
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest

from hsi.synth.config import SynthConfig, SynthError, synth_config
from hsi.synth.dataset import SynthInterrupted, file_hashes, generate, save_npz, split_of
from hsi.synth.humanise import ANNOTATION_FIELDS, SynthDataset
from msq.motion import Motion

# three scenes, four samples each: every action gets drawn, it runs in a few seconds
TINY = ["n_scenes=3", "per_scene=4", "progress=false", "seed=3"]


def _cfg(out: Path, *extra: str) -> SynthConfig:
    return synth_config([*TINY, f"out={out}", *extra])


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> Path:
    """The reference run: one worker, uninterrupted."""
    out = tmp_path_factory.mktemp("synth") / "w1"
    generate(_cfg(out, "workers=1"))
    return out


def test_layout_is_humanise_reformat(tiny: Path) -> None:
    with open(tiny / "annotation.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    assert tuple(rows[0]) == ANNOTATION_FIELDS
    body = [dict(zip(rows[0], r, strict=True)) for r in rows[1:]]
    assert len(body) >= 8
    assert len({r["action"] for r in body}) >= 3  # mixed actions
    assert {r["action"] for r in body} <= {"walk", "sit", "stand up", "lie"}
    for r in body:
        path = tiny / "motions" / f"{r['motion_id']}.npz"
        motion = Motion.load(path)  # the project's Motion NPZ, no pickles
        assert motion.joints.shape[1:] == (22, 3) and motion.fps == 30.0
        assert motion.text == r["text"] and r["text"]
        with np.load(path, allow_pickle=False) as data:
            assert data["transform"].shape == (4, 4)
        assert (tiny / "scenes" / r["scene_id"] / f"{r['scene_id']}_vh_clean_2.ply").is_file()
        assert r["scene_trans_x"] == "0.00000000"


def test_reader_gives_samples_with_scenes(tiny: Path) -> None:
    ds = SynthDataset(tiny, "all")
    assert len(ds) == len((tiny / "annotation.csv").read_text().splitlines()) - 1
    sample = ds[0]
    scene = sample.scene
    same = [i for i, a in enumerate(ds.annotations) if i and a.scene_id == sample.scene_id]
    assert same and ds[same[0]].scene is scene  # cached per scene
    inst = scene.instance(sample.target_id)
    assert inst.label == sample.target_label
    assert scene.meta.get("objects")  # the layout records came back with the ScanNet files
    # the placed motion sits where the text says: the anchor pelvis is near the target's box
    anchor = 0 if sample.action == "stand up" else -1
    pelvis = sample.motion.joints[anchor, 0]
    lo, hi = inst.aabb
    assert np.all(pelvis[:2] > lo[:2] - 1.2) and np.all(pelvis[:2] < hi[:2] + 1.2)
    meta = sample.motion.meta["sample"]
    assert meta["object_id"] == sample.target_id and meta["action"] == sample.action


def test_splits_are_by_scene(tiny: Path) -> None:
    lists = {s: set((tiny / "splits" / f"{s}.txt").read_text().split())
             for s in ("train", "val", "test")}
    assert not (lists["train"] & lists["val"] or lists["train"] & lists["test"]
                or lists["val"] & lists["test"])
    total = sum(len(SynthDataset(tiny, s)) for s in ("train", "val", "test"))
    assert total == len(SynthDataset(tiny, "all"))
    for block in range(3):  # exactly 8 / 1 / 1 in every block of ten scene indices
        got = [split_of(7, 10 * block + i) for i in range(10)]
        assert (got.count("train"), got.count("val"), got.count("test")) == (8, 1, 1)


def test_bytes_do_not_depend_on_workers(tiny: Path, tmp_path: Path) -> None:
    generate(_cfg(tmp_path / "w2", "workers=2"))
    assert file_hashes(tmp_path / "w2") == file_hashes(tiny)


def test_resume_after_a_crash_gives_the_same_bytes(tiny: Path, tmp_path: Path) -> None:
    out = tmp_path / "crash"
    with pytest.raises(SynthInterrupted):
        generate(_cfg(out, "workers=1", "stop_after=1"))
    manifest = json.loads((out / "manifest.json").read_text())
    assert len(manifest["completed"]) == 1 and not (out / "annotation.csv").exists()
    # a second crash mid-scene: a motion of an unfinished scene on disk, no shard
    left = sorted((tiny / "motions").glob("00002_*.npz"))[0]
    shutil.copy(left, out / "motions" / left.name)
    generate(_cfg(out, "workers=1"))
    assert file_hashes(out) == file_hashes(tiny)


def test_rerun_redoes_a_scene_missing_from_the_manifest(tiny: Path, tmp_path: Path) -> None:
    out = tmp_path / "copy"
    shutil.copytree(tiny, out)
    manifest = json.loads((out / "manifest.json").read_text())
    last = sorted(manifest["completed"])[-1]
    del manifest["completed"][last]
    (out / "manifest.json").write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n")
    (out / "shards" / f"{last}.json").unlink()
    shutil.rmtree(out / "scenes" / last)
    for p in (out / "motions").glob(f"{last[5:10]}_*.npz"):
        p.unlink()
    (out / "annotation.csv").unlink()
    generate(_cfg(out, "workers=1"))  # a finished rerun rewrites the same files
    assert file_hashes(out) == file_hashes(tiny)


def test_a_dataset_can_grow(tiny: Path, tmp_path: Path) -> None:
    out = tmp_path / "grow"
    generate(_cfg(out, "workers=1", "n_scenes=2"))
    generate(_cfg(out, "workers=2"))  # scene i depends on (seed, i) only
    assert file_hashes(out) == file_hashes(tiny)


def test_other_settings_in_the_same_folder_are_refused(tiny: Path, tmp_path: Path) -> None:
    out = tmp_path / "other"
    shutil.copytree(tiny, out)
    with pytest.raises(SynthError, match="other settings"):
        generate(_cfg(out, "seed=4"))
    # run-only settings (workers, progress) resume the same dataset
    assert generate(_cfg(out, "workers=2"))["samples"] == len(SynthDataset(tiny, "all"))
    generate(_cfg(out, "seed=4", "n_scenes=1", "per_scene=2", "overwrite=true"))
    ids = {p.stem for p in (out / "motions").glob("*.npz")}
    assert ids == {a.motion_id for a in SynthDataset(out, "all").annotations}
    assert [p.name for p in (out / "scenes").iterdir()] == ["synth00000_00"]


def test_config_checks_and_presets() -> None:
    small = synth_config(["preset=small"])
    assert small.n_scenes * small.per_scene >= 200 and small.out.endswith("synth_small")
    assert synth_config(["+preset=small", "n_scenes=2"]).n_scenes == 2
    assert synth_config(["align.tries=2"]).align["tries"] == 2
    with pytest.raises(SynthError, match="actions"):
        SynthConfig(actions=["dance"])
    with pytest.raises(SynthError, match="split"):
        SynthConfig(split=[0.5, 0.3, 0.3])
    assert "out" not in SynthConfig().generation()  # moving a dataset keeps it resumable
    assert asdict(SynthConfig())["actions"] == ["walk", "sit", "stand_up", "lie"]


def test_cli_and_single_action(tmp_path: Path) -> None:
    from hsi.cli import main

    out = tmp_path / "cli"
    assert main(["synth", "n_scenes=1", "per_scene=3", "actions=[walk]", "progress=false",
                 f"out={out}"]) == 0
    with open(out / "annotation.csv", newline="") as fh:
        actions = {r["action"] for r in csv.DictReader(fh)}
    assert actions == {"walk"}
    assert main(["synth", "actions=[fly]", f"out={tmp_path / 'bad'}"]) == 1


def test_small_dataset_function(tmp_path: Path) -> None:
    from hsi.synth.dataset import small_dataset

    root = small_dataset(tmp_path / "small", seed=1, n_scenes=1, per_scene=2)
    assert len(SynthDataset(root, "all")) == 2


def test_save_npz_has_fixed_bytes(tmp_path: Path) -> None:
    arrays = {"joints": np.ones((2, 22, 3), np.float32), "text": np.str_("hi")}
    a, b = save_npz(tmp_path / "a.npz", arrays), save_npz(tmp_path / "b.npz", arrays)
    assert a.read_bytes() == b.read_bytes()
    with zipfile.ZipFile(a) as zf:
        assert {i.date_time for i in zf.infolist()} == {(1980, 1, 1, 0, 0, 0)}
    with np.load(a, allow_pickle=False) as data:
        assert str(data["text"]) == "hi"
