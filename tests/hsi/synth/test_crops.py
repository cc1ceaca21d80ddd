"""hsi.synth.crops: stage-1 crops from a small `hsi synth` set hold the ground-truth map of their
own motion, the path lies inside the (jittered) square, and a rerun writes nothing new."""

from __future__ import annotations

import numpy as np
import pytest

from affordance.data import CropSet, load_crop
from affordance.maps import affordance_map
from hsi.synth.crops import build_cache
from hsi.synth.humanise import SynthDataset
from scenes.crop import apply_transform


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    from hsi.synth.dataset import small_dataset

    return small_dataset(tmp_path_factory.mktemp("synth") / "d", seed=2, n_scenes=1,
                         per_scene=3)


def test_crops_hold_the_map_of_their_motion(tiny, tmp_path):
    out = build_cache(tiny, "all", tmp_path / "crops", crops=2, jitter=True, workers=1,
                      progress=False)
    data = SynthDataset(tiny, "all")
    files = sorted(out.glob("*.npz"))
    assert len(files) == 2 * len(data)
    stamps = [f.stat().st_mtime_ns for f in files]
    build_cache(tiny, "all", out, crops=2, jitter=True, workers=1, progress=False)
    assert [f.stat().st_mtime_ns for f in files] == stamps           # resumed: nothing rewritten
    for sample in data:
        a, b = (load_crop(out / f"{sample.annotation.motion_id}_{k}.npz") for k in (0, 1))
        local = apply_transform(a.matrix, sample.motion.joints.astype(np.float64))
        np.testing.assert_allclose(a.map, affordance_map(a.xyz, local), atol=2e-3)  # float16
        assert np.abs(local[:, 0, :2]).max() <= 2.0 + 1e-6           # the path is in the square
        assert not np.allclose(a.matrix, b.matrix)                   # two different jitters
        assert a.texts[0] == sample.text and a.texts[1].split()[-1] in a.texts[1]
        assert len(a.xyz) == 8192 and a.label.max() <= 40 and (a.instance == a.target).any()
    assert len(CropSet(out)) == len(files)


def test_crops_from_afford_motions_files(tiny, tmp_path):
    """The same builder on afford-motion's layout (annotations.csv without object_label,
    motions_pos/<id>.npy (L, 66), ScanNet scans): train and test crops, no val split, each
    holding the map of its own motion."""
    from dataclasses import replace

    from hsi.synth.crops import main
    from hsi.synth.humanise import write_annotations
    from scenes.scannet import write_scannet

    data = SynthDataset(tiny, "all")
    root, scans = tmp_path / "afford", tmp_path / "scannet"
    (root / "motions_pos").mkdir(parents=True)
    rows, ids = [], {}
    for k, sample in enumerate(data):
        sid = ids.setdefault(sample.annotation.scene_id, f"scene{700 * len(ids):04d}_00")
        if not (scans / "scans" / sid).is_dir():
            write_scannet(sample.scene, scans / "scans" / sid, sid)
        np.save(root / "motions_pos" / f"{k:06d}.npy",
                sample.motion.joints.reshape(len(sample.motion.joints), 66).astype(np.float32))
        rows.append(replace(sample.annotation, motion_id=f"{k:06d}", scene_id=sid,
                            scene_trans=(0.0, 0.0, 0.0)))
    write_annotations(root / "annotations.csv", rows)
    main([f"dataset={root}", f"scannet={scans}", f"out={tmp_path / 'crops'}", "workers=1",
          "progress=false"])
    assert not (tmp_path / "crops" / "val").exists()
    made = sorted((tmp_path / "crops" / "train").glob("*.npz"))
    assert len(made) == 2 * len(rows)              # one scene (< 600: train), two crops each
    for path in made[::2]:
        crop = load_crop(path)
        k = int(path.stem.split("_")[0])
        joints = np.load(root / "motions_pos" / f"{k:06d}.npy").reshape(-1, 22, 3)
        local = apply_transform(crop.matrix, joints.astype(np.float64))
        np.testing.assert_allclose(crop.map, affordance_map(crop.xyz, local), atol=2e-3)
