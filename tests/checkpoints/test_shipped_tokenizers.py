"""The shipped tokenizers on held-out synthetic programmes (seeds never trained on, built by the
project's own corpus tool): the issue's quality target and the figures their CARD.md states."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
import torch

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "tools"))

import make_motion_corpus  # noqa: E402

from msq.tokenizer import MSQTokenizer  # noqa: E402
from msq.train import data as D  # noqa: E402
from msq.train.evaluate import EvalConfig, evaluate_checkpoint, windows_tensor  # noqa: E402


@pytest.fixture(scope="module")
def heldout(tmp_path_factory) -> Path:
    """The first 8 seeds of the held-out range the CARDs use (100000:100040)."""
    out = tmp_path_factory.mktemp("heldout")
    assert make_motion_corpus.main(["--out", str(out), "--seeds", "100000:100008"]) == 0
    return out


def _figures(name: str, heldout: Path) -> dict:
    cfg = EvalConfig(checkpoint=str(REPO / "checkpoints" / name), heldout=str(heldout),
                     cmu_takes=[])
    return evaluate_checkpoint(cfg)["synthetic_heldout"]


def test_h3d263_is_under_the_25_mm_target(heldout: Path) -> None:
    s = _figures("msq-h3d263", heldout)
    assert s["windows"] >= 20
    assert s["mpjpe_root_mm"] < 25.0 and s["mpjpe_local_mm"] < s["mpjpe_root_mm"]
    assert s["mpjpe_mm"] < 80.0  # heading drift included


def test_joints66_is_under_the_25_mm_target_root_aligned(heldout: Path) -> None:
    """The root-relative joints66 model; the absolute one before it was at 132.8 mm
    root-aligned and 145.8 mm global on the 40 held-out seeds."""
    s = _figures("msq-joints66", heldout)
    assert s["windows"] >= 20
    assert s["mpjpe_root_mm"] < 25.0
    assert s["mpjpe_mm"] < 130.0  # the pelvis position in the room
    # pelvis_mm is the decoded pelvis (channels 0-2) against the input's, by hand; it is most
    # of the global error, which root-aligned MPJPE removes
    model = MSQTokenizer.from_pretrained(REPO / "checkpoints" / "msq-joints66")
    x, n = windows_tensor(D.load_clips(str(heldout), "joints66", model.fps, model.dim), 196)
    rec = model.decode(model.encode(x, n), lengths=n)
    real = torch.arange(x.shape[1])[None] < n[:, None]
    want = float((rec[..., :3] - x[..., :3]).norm(dim=-1)[real].mean()) * 1000.0
    assert s["pelvis_mm"] == pytest.approx(want, rel=1e-4)
    assert s["mpjpe_root_mm"] < s["pelvis_mm"] < s["mpjpe_mm"]


@pytest.fixture(scope="module")
def everyday(tmp_path_factory) -> Path:
    """Everyday caption windows of held-out seeds (circles, side steps, gestures, jumps, ...),
    made by the corpus tool exactly as the CARD's held-out set (its first 10 seeds)."""
    import make_caption_corpus

    out = tmp_path_factory.mktemp("everyday")
    assert make_caption_corpus.main(["--out", str(out), "--seeds", "100000:100010", "--mix",
                                     "everyday", "--quiet"]) == 0
    return out


def test_h3d263_everyday_reconstructs_the_everyday_moves_the_old_one_misses(heldout, everyday):
    """The fine-tune on the everyday corpus (its CARD: 54.3 -> 26.8 mm root-aligned on 450
    held-out everyday windows) keeps the classic target and halves the error on the new
    moves."""
    new = _figures("msq-h3d263-everyday", everyday)
    old = _figures("msq-h3d263", everyday)
    assert new["windows"] >= 20
    assert new["mpjpe_root_mm"] < 0.75 * old["mpjpe_root_mm"]
    assert _figures("msq-h3d263-everyday", heldout)["mpjpe_root_mm"] < 25.0


def test_h3d263_gestures_gives_back_the_arms_the_everyday_one_leaves_at_rest(heldout, everyday):
    """`msq-h3d263-gestures` (its CARD: wrists 302.9 -> under 150 mm on 40 held-out gesture
    windows) moves the wrists of waves, claps and punches, keeps the scale 1-3 ids of
    `msq-h3d263-everyday` (the t2m bundle's coarse tokens mean what they meant), and stays under
    the classic 25 mm target."""
    import joint_errors as J

    from msq.motion import Motion
    from msq.train.evaluate import reconstruct_motion

    windows = J.pick(everyday, ["waves", "claps", "raises", "punch", "reaches up", "points"], 12)
    assert len(windows) >= 4
    new = MSQTokenizer.from_pretrained(REPO / "checkpoints" / "msq-h3d263-gestures")
    old = MSQTokenizer.from_pretrained(REPO / "checkpoints" / "msq-h3d263-everyday")
    wrists = {"new": [], "old": []}
    for path in windows:
        motion = Motion.load(path)
        for key, tok in (("new", new), ("old", old)):
            rec, ref, _ = reconstruct_motion(tok, motion)
            wrists[key].append(J.group_errors(rec.joints, ref.joints)["wrists"])
        feats = new.representation.encode(motion.resample(new.fps).joints)
        a, b = new.encode(feats), old.encode(feats)
        assert all(torch.equal(a[s], b[s]) for s in range(3))
    assert sum(wrists["new"]) < 0.6 * sum(wrists["old"])
    assert _figures("msq-h3d263-gestures", heldout)["mpjpe_root_mm"] < 25.0
