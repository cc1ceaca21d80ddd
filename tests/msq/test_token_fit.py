"""msq.tasks.token_fit: the torch root and joint integration are h3d263's; with the shipped
tokenizer, fitted pelvis tokens follow a real take's pelvis path far better than its own encoding
does, and fitted tokens bring an inpainted kept part back to the tokenizer's own error."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from msq.representation.h3d263 import recover_root
from msq.rotation import rotate_z
from msq.tasks.control import canonical_transform, trajectory_features
from msq.tasks.token_fit import (
    fit_ids,
    fit_pelvis_ids,
    joints_from_features,
    kept_part_loss,
    root_path,
)
from msq.tokenizer import MSQTokenizer
from msq_hsi.paths import CHECKOUT

TOKENIZER = CHECKOUT / "checkpoints" / "msq-t2m" / "tokenizer"


@pytest.fixture(scope="module")
def tok() -> MSQTokenizer:
    return MSQTokenizer.from_pretrained(TOKENIZER).eval()


@pytest.fixture(scope="module")
def take(cmu_dir):
    """Real CMU 131_01 (start, walk, stop) at 20 fps: its joints and its pelvis path's
    trajectory features in the canonical frame (the way trajectory control builds them)."""
    from msq.io import load_bvh

    joints = load_bvh(cmu_dir / "131_01.bvh").resample(20).joints[:140].astype(np.float64)
    traj = joints[:, 0]
    origin, yaw = canonical_transform(traj)
    mean = MSQTokenizer.from_pretrained(TOKENIZER).feature_mean.numpy()
    return joints, trajectory_features(rotate_z(traj - origin, yaw), mean, len(traj))


def _scale1_path_error(tok: MSQTokenizer, ids: torch.Tensor, feats: np.ndarray) -> float:
    """Mean distance (m) between the path MSQ(1, 1) of `ids` decodes to and the features'
    own, both integrated by the numpy reference."""
    ids_all = tok.encode(torch.from_numpy(feats)[None])
    ids_all[0] = ids[None]
    dec = tok.decode(ids_all, scales=[0], lengths=[len(feats)])[0].numpy()   # scale 0 only
    want = recover_root(feats.astype(np.float64))[1]
    got = recover_root(dec.astype(np.float64))[1]
    return float(np.linalg.norm(got - want, axis=1).mean())


def test_root_path_is_recover_root(take):
    joints, feats = take
    from msq.representation import get_representation

    real = get_representation("h3d263").encode(joints.astype(np.float32))
    for f in (real, feats):
        want = recover_root(f.astype(np.float64))[1]
        got = root_path(torch.from_numpy(f.astype(np.float64))).numpy()
        np.testing.assert_allclose(got, want, atol=1e-6)
    batch = root_path(torch.from_numpy(np.stack([feats, feats * 0.5]).astype(np.float64)))
    np.testing.assert_allclose(batch[1].numpy(), recover_root(feats * 0.5)[1], atol=1e-6)


def test_fitted_pelvis_tokens_follow_a_real_path(tok, take):
    _, feats = take
    before = [p.detach().clone() for p in tok.parameters()]
    fit = fit_pelvis_ids(tok, feats, iters=40)
    # the encoder's ids miss this real walk by 65 cm (the features are a path on the mean pose,
    # on this subject's own pelvis height); the fitted ones must come at least 2x closer
    assert fit.encoded_error_m > 0.4
    assert fit.fitted_error_m < min(0.3, fit.encoded_error_m / 2)
    # the reported figure is what decoding the ids gives, checked with the numpy integration
    assert _scale1_path_error(tok, fit.ids, feats) == pytest.approx(fit.fitted_error_m, abs=2e-3)
    assert fit.ids.shape == (tok.preset.token_counts(len(feats))[0],)
    assert int(fit.ids.min()) >= 0 and int(fit.ids.max()) < tok.codebook_sizes[0]
    # only the ids move: the weights are untouched and collect no gradient
    for p, q in zip(tok.parameters(), before, strict=True):
        assert p.grad is None and torch.equal(p, q)
    # the same ids when the caller samples under inference_mode (as msq.sampling does)
    with torch.inference_mode():
        assert fit_pelvis_ids(tok, feats, iters=40).ids.tolist() == fit.ids.tolist()


def test_fitted_pelvis_tokens_follow_a_curve_the_encoder_loses(tok):
    """A walk round a quarter circle of 3 m radius, 1.2 m/s: the encoder's pelvis tokens
    decode to a path about a metre off; the fitted ones to one within 15 cm."""
    angle = np.linspace(0.0, np.pi / 2, 80)
    arc = np.stack([3.0 * np.cos(angle), 3.0 * np.sin(angle), np.full(80, 0.95)], 1)
    origin, yaw = canonical_transform(arc)
    feats = trajectory_features(rotate_z(arc - origin, yaw), tok.feature_mean.numpy(), 80)
    fit = fit_pelvis_ids(tok, feats)
    assert fit.encoded_error_m > 0.8 and fit.fitted_error_m < 0.15
    assert _scale1_path_error(tok, fit.ids, feats) == pytest.approx(fit.fitted_error_m, abs=2e-3)


def test_no_fitting_steps_give_the_encoders_ids(tok, take):
    _, feats = take
    fit = fit_pelvis_ids(tok, feats, iters=0)
    own = tok.encode(torch.from_numpy(feats))
    assert fit.ids.tolist() == own[0].tolist()
    # the encoder's ids of every scale come back too (control fixes scale 1 among them)
    assert [e[0].tolist() for e in fit.encoded] == [o.tolist() for o in own]
    assert fit.fitted_error_m == pytest.approx(fit.encoded_error_m)
    # fitting only the first half of the path leaves the rest free: that half comes closer
    half = root_path(torch.from_numpy(feats[:70].astype(np.float64)))
    part = fit_pelvis_ids(tok, feats, half, iters=40)
    assert part.fitted_error_m < part.encoded_error_m


def test_bad_fitting_arguments(tok, take):
    _, feats = take
    with pytest.raises(ValueError, match=r"iters=-1: expected a number of fitting steps >= 0"):
        fit_pelvis_ids(tok, feats, iters=-1)
    with pytest.raises(ValueError, match=r"target: expected \(K, 3\) root positions with "
                                         r"1 <= K <= 140, got shape \(141, 3\)"):
        fit_pelvis_ids(tok, feats, np.zeros((141, 3)))


def test_joints_from_features_is_recover_from_ric(take):
    from msq.representation import get_representation
    from msq.representation.h3d263 import recover_from_ric

    joints, _ = take
    feats = get_representation("h3d263").encode(joints.astype(np.float32)).astype(np.float64)
    np.testing.assert_allclose(joints_from_features(torch.from_numpy(feats)).numpy(),
                               recover_from_ric(feats), atol=1e-6)


def test_fitted_tokens_bring_a_kept_suffix_back(tok, take, cmu_dir):
    """Inpainting's fit on real motion: the source is CMU 131_01; the 'sampled' ids keep its
    tokens over the kept last 30 % and carry another real take's (19_14) everywhere else, the
    way a generated prefix differs from the source. Their decoded kept part is farther from the
    source's than the tokenizer's own round trip; fitted, it comes within 1.5x of that, and
    the generated part moves less the more `reg_weight` holds it."""
    from msq.io import load_bvh
    from msq.representation import get_representation
    from msq.tasks.inpaint import kept_frames, temporal_fixed_mask

    rep = get_representation("h3d263")
    joints, _ = take
    src = rep.encode(joints[:121].astype(np.float32))                    # (120, 263)
    other = load_bvh(cmu_dir / "19_14.bvh").resample(20).joints.astype(np.float32)
    other = np.concatenate([other, other[::-1], other])[:121]           # a short take, looped
    frames = len(src)
    kept = kept_frames(frames, "suffix")
    src_ids = tok.encode(torch.from_numpy(src)[None])
    other_ids = tok.encode(torch.from_numpy(rep.encode(other))[None])
    fixed = temporal_fixed_mask(kept, [int((i >= 0).sum()) for i in src_ids], tok.downsample)
    sampled = [torch.where(f, s, o) for f, s, o in zip(fixed, src_ids, other_ids, strict=True)]
    movable = [~f for f in fixed]
    with torch.no_grad():
        start = tok.decode(sampled, lengths=[frames])[0]
        own = tok.decode(src_ids, lengths=[frames])[0]
    free = torch.zeros(start.shape, dtype=torch.bool)
    free[torch.from_numpy(~kept)] = True
    rows = torch.from_numpy(kept)

    def kept_error(raw: torch.Tensor) -> float:
        return float(kept_part_loss(src, rows, slice(None), start, free, tok.std, 0.0)(raw))

    changes, errors = [], []
    for reg in (0.0, 1.0):
        fit = fit_ids(tok, sampled, movable, frames,
                      kept_part_loss(src, rows, slice(None), start, free, tok.std, reg), 60)
        with torch.no_grad():
            out = tok.decode(fit.ids, lengths=[frames])[0]
        for f, a, b in zip(fixed, fit.ids, sampled, strict=True):
            assert torch.equal(a[f], b[f])                     # the source's tokens stay
        errors.append(kept_error(out))
        changes.append(float(((out - start) / tok.std)[free].abs().mean()))
    # this tokenizer's own round trip of the real take is 119 mm off on the suffix (real takes
    # are its weak point, README "The MSQ tokenizer"); the sampled ids 138 mm
    assert kept_error(start) > kept_error(own)
    assert errors[0] < min(0.9 * kept_error(start), 1.5 * kept_error(own))
    # holding the generated part (reg 1) moves it less and keeps the kept part less well
    assert changes[1] < changes[0] and errors[1] >= errors[0]


def test_fit_ids_refuses_what_it_cannot_fit(tok, take):
    _, feats = take
    ids = tok.encode(torch.from_numpy(feats)[None])
    movable = [torch.ones_like(i, dtype=torch.bool) for i in ids]

    def loss(raw):
        return raw.abs().mean()

    with pytest.raises(ValueError, match=r"scale 0: expected ids and movable of one motion"):
        fit_ids(tok, [torch.cat([i, i]) for i in ids], movable, len(feats), loss, 1)
    with pytest.raises(ValueError, match=r"scale 0: 11 ids, but 96 frames take 8"):
        fit_ids(tok, ids, movable, 96, loss, 1)
    with pytest.raises(ValueError, match=r"expected 6 scales, got 5 / 6"):
        fit_ids(tok, ids[:5], movable, len(feats), loss, 1)
    with pytest.raises(ValueError, match=r"target: NaN or inf"):
        fit_pelvis_ids(tok, feats, np.full((10, 3), np.nan))
