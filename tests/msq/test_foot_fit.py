"""msq.tasks.foot_fit: the loss measures what it says on a real take; with the shipped bundle,
foot-fitted text-to-motion skates far less than sampled and keeps its path, and foot-fitted
trajectory control brings the root all scales decode to onto the asked path."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from msq.metrics import airborne, foot_skating
from msq.task_configs import FootFitWeights
from msq.tasks.common import TaskError, decode_features
from msq.tasks.foot_fit import fit_feet_batch, fit_feet_ids, foot_fit_loss
from msq.tasks.token_fit import root_path
from msq_hsi.paths import CHECKOUT

BUNDLE = CHECKOUT / "checkpoints" / "msq-t2m"


@pytest.fixture(scope="module")
def gen():
    from msq.transformer_io import load_generator

    return load_generator(BUNDLE)


@pytest.fixture(scope="module")
def walk(cmu_dir):
    """Real CMU 131_01 (start, walk, stop), 140 frames at 20 fps, as raw h3d263 features."""
    from msq.io import load_bvh
    from msq.representation import get_representation

    joints = load_bvh(cmu_dir / "131_01.bvh").resample(20).joints[:140]
    return torch.from_numpy(get_representation("h3d263").encode(joints).astype(np.float64))


def test_loss_terms_on_a_real_walk(walk):
    goal = root_path(walk)
    path_only = foot_fit_loss(walk, goal, FootFitWeights(1, 0, 0, 0), 20.0)
    assert float(path_only(walk)) == pytest.approx(0.0, abs=1e-6)
    lifted = walk.clone()                     # the whole body 10 cm higher
    lifted[:, 3] += 0.1
    lifted[:, 4:67].view(-1, 21, 3)[..., 1] += 0.1
    assert float(path_only(lifted)) == pytest.approx(0.1, abs=1e-6)
    pose_only = foot_fit_loss(walk, goal, FootFitWeights(0, 1, 0, 0), 20.0)
    assert float(pose_only(lifted)) == pytest.approx(0.0, abs=1e-6)   # pelvis-relative
    pelvis_up = walk.clone()                  # the pelvis alone (h3d263 stores heights)
    pelvis_up[:, 3] += 0.1
    assert float(pose_only(pelvis_up)) == pytest.approx(0.1 * 21 / 22, abs=1e-6)
    skate = foot_fit_loss(walk, goal, FootFitWeights(0, 0, 1, 0), 20.0)
    sliding = walk.clone()
    sliding[:, 1:3] *= 2.0                    # the body travels twice as far on the same steps
    real = float(skate(walk))
    assert float(skate(sliding)) > 2.0 * real > 0.0
    ground = foot_fit_loss(walk, goal, FootFitWeights(0, 0, 0, 1), 20.0)
    assert float(ground(walk)) == pytest.approx(0.0, abs=1e-6)
    # feet 10 cm up, less what the allowance gives where the lowest foot was under 2 cm
    assert 0.08 - 1e-6 <= float(ground(lifted)) <= 0.1 + 1e-6
    assert float(ground(pelvis_up)) == pytest.approx(0.0, abs=1e-6)


def _figures(gen, ids, frames):
    rep = gen.tokenizer.representation
    out = []
    for f in decode_features(gen, ids, frames):
        j = rep.decode(f.numpy())
        j = j - np.array([0.0, 0.0, j[..., 2].min()])
        out.append((foot_skating(j, 20.0).ratio, airborne(j)))
    return np.array(out)


def test_fitted_text_to_motion_skates_less(gen):
    from msq.tasks import generate_ids

    texts = ["a person walks forward", "a person jogs forward",
             "a person walks forward and turns around"]
    ids, frames = generate_ids(gen, texts, [120] * 3, cfg_scale=4.0, seed=0)
    fitted, found = fit_feet_batch(gen.tokenizer, ids, frames)
    before, after = _figures(gen, ids, frames), _figures(gen, fitted, frames)
    # sampled walks skate at about 0.3 (real 0.03); the fit takes off more than 40 % of it
    assert before[:, 0].mean() > 0.15
    assert after[:, 0].mean() < 0.6 * before[:, 0].mean()
    # not by lifting a walking body off the floor (a skate term alone raised its airborne
    # share to 0.3); the jog may gain flight phases: a real one has them (CMU 02_03: 0.48)
    walks = [0, 2]
    assert after[walks, 1].max() < before[walks, 1].max() + 0.05
    for g in found:
        assert g.loss_after <= g.loss_before
        assert g.pose_change_mm < 120.0 and g.path_error_cm[1] < 15.0
        assert g.path_error_cm[0] == pytest.approx(0.0, abs=1e-6)   # its own path
    # what the summary says is what the ids decode to
    feats = decode_features(gen, fitted, frames)
    sampled = decode_features(gen, ids, frames)
    for g, f, s in zip(found, feats, sampled, strict=True):
        err = (root_path(f.double()) - root_path(s.double())).norm(dim=-1).mean()
        assert float(err) * 100.0 == pytest.approx(g.path_error_cm[1], abs=0.05)


def test_fitted_control_follows_a_real_path(gen, cmu_dir):
    from msq.io import load_bvh
    from msq.tasks.control import control_batch

    path = load_bvh(cmu_dir / "131_01.bvh").resample(20).joints[:140, 0]
    kw = dict(num=2, root="generated", cfg_scale=4.0, seed=0)
    plain = control_batch(gen, path, "a person walks forward", foot_fit_iters=0, **kw)
    fitted = control_batch(gen, path, "a person walks forward", foot_fit_iters=60, **kw)
    for p, g in zip(plain, fitted, strict=True):
        assert p.meta["foot_fit"] is None
        # the pelvis tokens stay fixed; every other scale may move
        assert g.meta["ids"][0] == p.meta["ids"][0]
        assert g.meta["ids"][1:] != p.meta["ids"][1:]
        # the figure measured in the asked frame is the one the fit reports (canonical frame)
        assert g.meta["generated_pelvis_error_cm"] == pytest.approx(
            g.meta["foot_fit"]["path_error_cm"][1], abs=0.1)
        assert g.meta["foot_fit"]["path_error_cm"][0] == pytest.approx(
            p.meta["generated_pelvis_error_cm"], abs=0.1)
    # sampled, the root all scales decode to is 0.8-1.1 m off this real walk; fitted, it
    # comes at least 2x closer
    mean_plain = np.mean([m.meta["generated_pelvis_error_cm"] for m in plain])
    mean_fitted = np.mean([m.meta["generated_pelvis_error_cm"] for m in fitted])
    assert mean_fitted < 0.5 * mean_plain


def test_bad_foot_fit_settings(gen):
    from msq.tasks import generate
    from msq.tasks.control import control_batch

    with pytest.raises(TaskError, match="foot_fit_iters=-1"):
        generate(gen, "a person walks", 40, foot_fit_iters=-1)
    with pytest.raises(TaskError, match="foot_fit_iters=True"):
        control_batch(gen, np.c_[np.zeros((20, 1)), np.linspace(0, 1, 20), np.full(20, 0.9)],
                      foot_fit_iters=True)
    ids = gen.tokenizer.encode(torch.zeros(1, 40, 263))
    with pytest.raises(ValueError, match=r"goal: expected \(K, 3\)"):
        fit_feet_ids(gen.tokenizer, ids, 40, goal=torch.zeros(41, 3), iters=1)


def test_only_h3d263_tokenizers_are_foot_fitted(gen):
    from msq.tasks.token_fit import reads_features
    from msq.tokenizer import MSQTokenizer

    assert reads_features(gen.tokenizer)
    # joints66 stores positions, not h3d263's channels: the fit's joint formulas do not apply
    assert not reads_features(MSQTokenizer.from_pretrained(CHECKOUT / "checkpoints" /
                                                         "msq-joints66"))


def test_inpainting_foot_terms_keep_the_kept_part(gen, cmu_dir):
    from msq.io import load_bvh
    from msq.tasks import inpaint

    take = load_bvh(cmu_dir / "131_01.bvh").resample(20)
    take = take.copy(joints=take.joints[:120])
    plain, _ = inpaint(gen, take, "suffix", text="a person walks forward", cfg_scale=4.0)
    feet, _ = inpaint(gen, take, "suffix", text="a person walks forward", cfg_scale=4.0,
                      fit_feet=True)
    assert not plain.meta["fit_feet"] and feet.meta["fit_feet"]
    assert feet.meta["ids"] != plain.meta["ids"]            # the terms moved the fit
    # the kept part stays within the bar: 1.5x the tokenizer's own round trip
    assert feet.meta["tokens_kept_error_mm"] < 1.5 * feet.meta["tokenizer_kept_error_mm"]
    upper, _ = inpaint(gen, take, "upper", cfg_scale=4.0, fit_feet=True)
    assert not upper.meta["fit_feet"]                       # upper keeps the legs


def test_foot_fit_refuses_what_it_cannot_use(gen, walk):
    from msq.tasks import inpaint
    from msq.tasks.common import TaskError as Refused

    goal = root_path(walk)
    with pytest.raises(ValueError, match="where: expected a"):
        foot_fit_loss(walk, goal, FootFitWeights(), 20.0, where=np.arange(len(walk)))
    ids = gen.tokenizer.encode(walk.float()[None])
    with pytest.raises(ValueError, match="goal: NaN or inf"):
        fit_feet_ids(gen.tokenizer, ids, len(walk), goal=torch.full((10, 3), float("nan")))
    with pytest.raises(ValueError, match="frames: 2 lengths for a batch of 1"):
        fit_feet_batch(gen.tokenizer, ids, [len(walk), len(walk)])
    from msq.motion import Motion

    with pytest.raises(Refused, match="fit_feet='false': expected true or false"):
        inpaint(gen, Motion(np.zeros((40, 22, 3)), 20.0), "suffix", fit_feet="false")
