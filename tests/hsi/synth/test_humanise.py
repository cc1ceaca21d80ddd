"""HUMANISE-format readers: annotation.csv, the real release's SMPL-X pickles (files written
here in its exact layout), afford-motion's motions_pos, and the pickle / smplx safeguards."""

from __future__ import annotations

import os
import pickle
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from hsi.synth.humanise import (
    ANNOTATION_FIELDS,
    AffordMotionDataset,
    Annotation,
    DatasetError,
    HumaniseDataset,
    SmplxParams,
    read_annotations,
    read_humanise_motion,
    smplx_joints,
    smplx_model_file,
    translate_scene,
    write_annotations,
    write_humanise_motion,
)
from scenes.demo import demo_scene
from scenes.scannet import write_scannet

# the header and first row of HUMANISE's re-formatted annotation.csv (dataset/dataset.md)
HUMANISE_CSV = ("motion_id,scene_id,scene_trans_x,scene_trans_y,scene_trans_z,object_id,"
                "object_label,object_semantic_label,action,text\n"
                "000000,scene0000_00,-4.11121502,-4.17789347,-0.06122726,37,bed,4,lie,"
                "lie on the bed\n"
                "000001,scene0700_00,-1.00000000,-2.00000000,0.00000000,3,chair,5,sit,"
                "\"sit on the chair, the one by the desk\"\n")
TRANS = (-4.11121502, -4.17789347, -0.06122726)


def _params(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A HUMANISE motion pkl's content: ((L, 159) float32 params, (10,) float32 betas)."""
    rng = np.random.default_rng(seed)
    params = rng.normal(0, 0.1, (n, 159)).astype(np.float32)
    params[:, :3] = np.linspace([0, 0, 0.9], [1, 0, 0.9], n)  # transl
    return params, rng.normal(0, 1, 10).astype(np.float32)


@pytest.fixture
def humanise_root(tmp_path: Path) -> tuple[Path, Path]:
    """A HUMANISE release folder (annotation.csv, motions/*.pkl written with pickle.dump as
    re-format.py does) and a ScanNet folder holding scene0000_00 and scene0700_00."""
    root, scans = tmp_path / "HUMANISE", tmp_path / "scannet"
    (root / "motions").mkdir(parents=True)
    (root / "annotation.csv").write_text(HUMANISE_CSV)
    for k, n in enumerate((12, 7)):
        with open(root / "motions" / f"{k:06d}.pkl", "wb") as fp:
            pickle.dump(_params(n, k), fp)
    scene = demo_scene("demo:bedroom")
    for sid in ("scene0000_00", "scene0700_00"):
        write_scannet(scene, scans / "scans" / sid, sid)
    return root, scans


def test_annotation_columns_match_the_release(tmp_path: Path) -> None:
    path = tmp_path / "annotation.csv"
    path.write_text(HUMANISE_CSV)
    rows = read_annotations(path)
    assert rows[0] == Annotation("000000", "scene0000_00", TRANS, 37, "bed", 4, "lie",
                                 "lie on the bed")
    assert rows[1].text == "sit on the chair, the one by the desk"
    write_annotations(tmp_path / "again.csv", rows)
    assert read_annotations(tmp_path / "again.csv") == rows
    assert (tmp_path / "again.csv").read_text().splitlines()[0] == ",".join(ANNOTATION_FIELDS)
    (tmp_path / "bad.csv").write_text("motion_id,scene_id\n0,scene0000_00\n")
    with pytest.raises(DatasetError, match="missing column"):
        read_annotations(tmp_path / "bad.csv")


def test_pickles_need_an_explicit_yes(humanise_root) -> None:
    root, _ = humanise_root
    pkl = root / "motions" / "000000.pkl"
    with pytest.raises(DatasetError, match="allow_pickle=True"):
        read_humanise_motion(pkl)
    p = read_humanise_motion(pkl, allow_pickle=True)
    params, betas = _params(12, 0)
    assert p.transl.shape == (12, 3) and p.body_pose.shape == (12, 63)
    assert p.hand_pose.shape == (12, 90) and p.betas.shape == (10,)
    np.testing.assert_array_equal(np.concatenate(p.to_array()[:1], 0), params)
    np.testing.assert_array_equal(p.betas, betas)
    write_humanise_motion(root / "copy.pkl", p)
    np.testing.assert_array_equal(read_humanise_motion(root / "copy.pkl", allow_pickle=True)
                                  .global_orient, params[:, 3:6])


def test_even_allowed_pickles_rebuild_only_arrays(tmp_path: Path) -> None:
    class Evil:
        def __reduce__(self):
            return (os.system, ("echo pwned",))

    path = tmp_path / "evil.pkl"
    path.write_bytes(pickle.dumps((Evil(), np.zeros(10))))
    with pytest.raises(DatasetError, match="refusing to unpickle"):
        read_humanise_motion(path, allow_pickle=True)
    # a pickle from numpy 1.x names numpy.core; protocol 2 as Python 3.8 would write it
    old = pickle.dumps(_params(3), protocol=2).replace(b"numpy._core", b"numpy.core")
    (tmp_path / "old.pkl").write_bytes(old)
    assert read_humanise_motion(tmp_path / "old.pkl", allow_pickle=True).transl.shape == (3, 3)
    (tmp_path / "wrong.pkl").write_bytes(pickle.dumps((np.zeros((4, 100)), np.zeros(10))))
    with pytest.raises(DatasetError, match="159"):
        read_humanise_motion(tmp_path / "wrong.pkl", allow_pickle=True)


def test_smplx_missing_is_a_clear_error(monkeypatch, tmp_path: Path) -> None:
    p = SmplxParams.from_array(*_params(4))
    monkeypatch.setitem(sys.modules, "smplx", None)  # import smplx -> ImportError
    with pytest.raises(DatasetError, match="pip install smplx"):
        smplx_joints(p, tmp_path)
    with pytest.raises(DatasetError, match="smplx_model_path"):
        smplx_model_file(None)
    with pytest.raises(FileNotFoundError, match="SMPLX_NEUTRAL"):
        smplx_model_file(tmp_path)


FAKE_SMPLX = '''
"""A stand-in for the smplx package: joints = transl + a fixed offset per joint."""
import torch
CALLS = []

class _Out:
    def __init__(self, joints):
        self.joints = joints

class _Model:
    num_expression_coeffs = 10
    def __init__(self, batch_size):
        self.batch_size = batch_size
    def __call__(self, **kw):
        # the real SMPLX needs every input at the batch size it was created with
        assert {len(v) for v in kw.values()} == {self.batch_size}
        CALLS.append({k: tuple(v.shape) for k, v in kw.items()})
        offsets = torch.arange(127 * 3, dtype=torch.float32).reshape(1, 127, 3) / 1000
        return _Out(kw["transl"][:, None, :] + offsets + kw["betas"][:, :1, None])

def create(model_path, **kw):
    CALLS.append({"model_path": model_path, **kw})
    return _Model(kw["batch_size"])
'''


@pytest.fixture
def fake_smplx(tmp_path: Path, monkeypatch):
    pkg = tmp_path / "fake" / "smplx"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text(textwrap.dedent(FAKE_SMPLX))
    monkeypatch.syspath_prepend(str(tmp_path / "fake"))
    monkeypatch.delitem(sys.modules, "smplx", raising=False)
    model = tmp_path / "body_models" / "smplx"
    model.mkdir(parents=True)
    (model / "SMPLX_NEUTRAL.npz").write_bytes(b"")
    yield tmp_path / "body_models"
    sys.modules.pop("smplx", None)


def test_humanise_reader_end_to_end(humanise_root, fake_smplx) -> None:
    root, scans = humanise_root
    with pytest.raises(DatasetError, match="allow_pickle"):
        HumaniseDataset(root, scans, fake_smplx)[0]
    ds = HumaniseDataset(root, scans, fake_smplx, allow_pickle=True)
    assert len(ds) == 2 and ds.scene_ids == ["scene0000_00", "scene0700_00"]
    sample = ds[0]
    params, betas = _params(12, 0)
    assert sample.motion.joints.shape == (12, 22, 3) and sample.motion.fps == 30.0
    pelvis_offset = np.array([0.0, 0.001, 0.002])  # the fake model's joint 0
    np.testing.assert_allclose(sample.motion.joints[:, 0], params[:, :3] + betas[0]
                               + pelvis_offset, atol=1e-6)
    import smplx

    assert smplx.CALLS[0]["model_path"].endswith("SMPLX_NEUTRAL.npz")
    assert smplx.CALLS[0]["use_pca"] is False
    assert smplx.CALLS[1]["left_hand_pose"] == (12, 45) and smplx.CALLS[1]["body_pose"] == (12, 63)
    chunked = smplx_joints(SmplxParams.from_array(params, betas), fake_smplx, batch=5)
    np.testing.assert_array_equal(chunked, sample.motion.joints)  # 5 + 5 + 2 (padded) frames
    # the scene is the raw ScanNet scan moved by scene_trans (HUMANISE's frame)
    raw = demo_scene("demo:bedroom")
    np.testing.assert_allclose(sample.scene.bounds, raw.bounds + np.array(TRANS), atol=1e-5)
    assert sample.target_id == 37 and sample.action == "lie" and sample.text == "lie on the bed"
    assert [len(HumaniseDataset(root, scans, split=s)) for s in ("train", "test")] == [1, 1]
    zero = HumaniseDataset(root, scans, fake_smplx, allow_pickle=True, zero_betas=True)[0]
    np.testing.assert_allclose(zero.motion.joints[:, 0], params[:, :3] + pelvis_offset,
                               atol=1e-6)


def test_real_smplx_forward_pass(humanise_root) -> None:
    smplx = pytest.importorskip("smplx", reason="the smplx package is not installed (optional; "
                                "pip install smplx to run the real SMPL-X forward pass)")
    model = os.environ.get("SMPLX_MODEL_PATH")
    if not model:
        pytest.skip("SMPLX_MODEL_PATH (folder with smplx/SMPLX_NEUTRAL.npz) is not set")
    assert smplx is not None
    root, scans = humanise_root
    joints = HumaniseDataset(root, scans, model, allow_pickle=True)[0].motion.joints
    bones = np.linalg.norm(joints[:, 4] - joints[:, 1], axis=-1)  # left thigh
    assert joints.shape == (12, 22, 3) and 0.3 < bones.mean() < 0.5


def test_afford_motion_positions(humanise_root, tmp_path: Path) -> None:
    _, scans = humanise_root
    root = tmp_path / "afford"
    (root / "motions_pos").mkdir(parents=True)
    lines = HUMANISE_CSV.splitlines()
    drop = lines[0].split(",").index("object_label")
    csv_text = "\n".join(",".join(c for k, c in enumerate(line.split(",")) if k != drop)
                         for line in lines[:2]) + "\n"
    (root / "annotations.csv").write_text(csv_text)  # afford-motion: no object_label column
    pos = np.random.default_rng(0).normal(size=(9, 66)).astype(np.float32)
    np.save(root / "motions_pos" / "000000.npy", pos)
    ds = AffordMotionDataset(root, scans)
    sample = ds[0]
    np.testing.assert_array_equal(sample.motion.joints, pos.reshape(9, 22, 3))
    assert sample.target_label == "" and sample.annotation.object_semantic_label == 4


def test_translate_scene_keeps_instances() -> None:
    scene = demo_scene("demo:office")
    moved = translate_scene(scene, (1.0, -2.0, 0.5))
    np.testing.assert_allclose(moved.bounds, scene.bounds + [1.0, -2.0, 0.5])
    assert [(i.id, i.label) for i in moved.instances] == [(i.id, i.label)
                                                          for i in scene.instances]
    assert translate_scene(scene, (0, 0, 0)) is scene
