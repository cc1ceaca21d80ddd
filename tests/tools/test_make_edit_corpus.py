"""tools/make_edit_corpus.py: triplet files, edits that change what they say, determinism,
resume and the train / held-out split."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools"))

import make_edit_corpus as M  # noqa: E402

from hsi.synth.edits import EDITS  # noqa: E402

CFG = M.EditCorpusConfig()
# seeds whose drawn edit is known (a change in the seeding shows up here first)
SEED_OF = {"walk_faster": 6, "walk_slower": 1, "raise_right_arm": 3, "raise_left_arm": 46,
           "sit_slower": 18, "stand_faster": 30, "lie_slower": 9, "swing_arms_more": 49}


@pytest.fixture(scope="module")
def triplets() -> dict[str, dict]:
    out = {}
    for key, seed in SEED_OF.items():
        arrays = M.triplet_arrays(seed, CFG)
        out[key] = {**arrays, "meta": json.loads(str(arrays["meta"])), "text": str(arrays["text"])}
    return out


def _speed(j: np.ndarray, fps: float) -> float:
    """Mean horizontal pelvis speed over the frames where it moves faster than 0.1 m/s."""
    v = np.linalg.norm(np.diff(j[:, 0, :2].astype(np.float64), axis=0), axis=1) * fps
    return float(v[v > 0.1].mean())


def test_seeded_edits_are_the_expected_ones(triplets):
    for key, t in triplets.items():
        assert t["meta"]["edit"] == key and t["meta"]["seed"] == SEED_OF[key]
        assert t["text"].split("\n") == list(EDITS[key].texts)


def test_walk_speed_edits(triplets):
    fast, slow = triplets["walk_faster"], triplets["walk_slower"]
    assert _speed(fast["target_joints"], 30) > 1.15 * _speed(fast["source_joints"], 30)
    assert _speed(slow["target_joints"], 30) < 0.85 * _speed(slow["source_joints"], 30)
    old, new = fast["meta"]["changes"]["speed"]
    assert new == pytest.approx(1.35 * old)


def test_arm_raise_lifts_that_wrist_only(triplets):
    for key, wrist, other in (("raise_right_arm", 21, 20), ("raise_left_arm", 20, 21)):
        t = triplets[key]
        lift = (t["target_joints"][:, wrist, 2] - t["source_joints"][:, wrist, 2]).mean()
        rest = np.abs(t["target_joints"][:, other, 2] - t["source_joints"][:, other, 2]).mean()
        assert lift > 0.5 and rest < 0.02, (key, lift, rest)


def test_timing_edits_change_the_duration(triplets):
    assert len(triplets["sit_slower"]["target_joints"]) > len(triplets["sit_slower"]
                                                              ["source_joints"])
    assert len(triplets["stand_faster"]["target_joints"]) < len(triplets["stand_faster"]
                                                                ["source_joints"])
    assert len(triplets["lie_slower"]["target_joints"]) > len(triplets["lie_slower"]
                                                              ["source_joints"])


def test_arm_swing_edit_swings_wider(triplets):
    t = triplets["swing_arms_more"]
    # wrist travel relative to the pelvis, fore-aft and up-down together
    def swing(j):
        return float(np.ptp(j[:, 20] - j[:, 0], axis=0).sum())
    assert swing(t["target_joints"]) > 1.3 * swing(t["source_joints"])


def test_files_keys_shapes_crop_determinism_and_resume(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    assert M.main(["--out", str(a), "--seeds", "0:4", "--quiet"]) == 0
    assert M.main(["--out", str(b), "--seeds", "0:4", "--quiet"]) == 0
    files = sorted(a.glob("triplet_*.npz"))
    assert [p.name for p in files] == [f"triplet_{s:06d}.npz" for s in range(4)]
    limit = int(CFG.max_s * 30 + 1e-6)
    for p in files:
        assert p.read_bytes() == (b / p.name).read_bytes()
        t = M.load_triplet(p)
        for k in ("source_joints", "target_joints"):
            assert t[k].dtype == np.float32 and t[k].ndim == 3 and t[k].shape[1:] == (22, 3)
            assert 30 <= len(t[k]) <= limit
        assert t["fps"] == 30.0 and t["text"].strip()
        assert t["meta"]["edit"] in EDITS and t["meta"]["seed"] == int(p.stem[-6:])
        assert not np.array_equal(t["source_joints"][:min(len(t["source_joints"]),
                                                           len(t["target_joints"]))],
                                  t["target_joints"][:len(t["source_joints"])])
    # seed 1 (walk slower) is longer than 9.8 s: cropped, the same first frames of each
    t1 = M.load_triplet(a / "triplet_000001.npz")
    assert t1["meta"]["cropped_to"] == limit and len(t1["target_joints"]) == limit
    assert t1["meta"]["target_frames"] > limit
    marker = a / "triplet_000002.npz"
    M.save_npz(marker, {"source_joints": np.zeros((1, 22, 3), np.float32)})
    kept = marker.read_bytes()
    (a / "triplet_000003.npz").unlink()
    assert M.main(["--out", str(a), "--seeds", "0:4", "--quiet"]) == 0
    assert marker.read_bytes() == kept
    assert "triplet_000002.npz" in (a / "summary.json").read_text()  # named as unreadable
    assert (a / "triplet_000003.npz").read_bytes() == (b / "triplet_000003.npz").read_bytes()


def test_load_triplet_names_missing_keys(tmp_path):
    np.savez(tmp_path / "bad.npz", source_joints=np.zeros((2, 22, 3), np.float32))
    with pytest.raises(KeyError, match="target_joints"):
        M.load_triplet(tmp_path / "bad.npz")


def test_heldout_and_train_seed_ranges_are_disjoint(tmp_path):
    with pytest.raises(SystemExit):
        M.main(["--out", str(tmp_path), "--seeds", "99990:100010", "--quiet"])
    train = M.triplet_arrays(0, CFG)["source_joints"]
    held = M.triplet_arrays(M.HELDOUT_START, CFG)["source_joints"]
    assert train.shape != held.shape or not np.allclose(train, held)
