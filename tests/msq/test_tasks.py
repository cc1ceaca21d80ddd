"""Generation tasks (msq.tasks) on the real h3d263 tokenizer, a tiny random transformer and the
real MiniLM text encoder: fixed tokens survive sampling, lengths and rates are what was asked,
bad input gives specific errors. A random transformer makes no claim about motion quality."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from msq.axes import zup_to_yup
from msq.rotation import rotate_z
from msq.tasks import TaskError, control, edit, generate, generate_ids, inpaint
from msq.tasks.common import decode_features, encode_ids, motion_features, text_encoder
from msq.tasks.control import canonical_transform, trajectory_features
from msq.tasks.inpaint import kept_frames, temporal_fixed_mask
from msq.tasks.token_fit import fit_pelvis_ids, root_path
from msq.text import TextEncoderError
from tests.msq.tasks_helpers import MAX_STEPS, tiny_generator, walk_motion


@pytest.fixture(scope="module")
def gen():
    torch.set_num_threads(1)
    text_encoder(None)  # load MiniLM once, in setup (importing transformers takes seconds)
    return tiny_generator()


@pytest.fixture(scope="module")
def source(gen):
    motion = walk_motion(61)
    feats = motion_features(gen, motion)
    ids = encode_ids(gen, feats)
    rec = gen.tokenizer.representation.decode(decode_features(gen, ids, [len(feats)])[0].numpy())
    return motion, feats, ids, rec


def test_generate_gives_the_asked_lengths_at_20_fps(gen):
    motions = generate(gen, ["a person walks forward", "someone jumps"], [40, 24], seed=3)
    assert [m.num_frames for m in motions] == [40, 24]
    assert all(m.fps == 20.0 and m.joints.shape[1:] == (22, 3) for m in motions)
    assert motions[1].text == "someone jumps"
    for m, frames in zip(motions, [40, 24], strict=True):
        assert [len(i) for i in m.meta["ids"]] == gen.tokenizer.preset.token_counts(frames)
    again = generate(gen, ["a person walks forward", "someone jumps"], [40, 24], seed=3)
    np.testing.assert_array_equal(again[0].joints, motions[0].joints)  # the seed decides
    other = generate(gen, ["a person walks forward", "someone jumps"], [40, 24], seed=4)
    assert other[0].meta["ids"] != motions[0].meta["ids"]


def test_generate_length_from_the_estimator_or_a_clear_error(gen):
    with pytest.raises(TaskError, match="no length estimator"):
        generate(gen, "a person walks")
    with_length = tiny_generator(length=True)
    ids, frames = generate_ids(with_length, ["a person walks", "a person runs"])
    assert all(8 <= f <= 4 * MAX_STEPS and f % 4 == 0 for f in frames)
    assert [int((i[0] >= 0).sum()) for i in ids] == with_length.tokenizer.preset.token_counts(
        frames[0])


def test_generate_bad_input(gen, tmp_path):
    with pytest.raises(TaskError, match="text 1 is empty"):
        generate(gen, ["walk", "  "], 40)
    with pytest.raises(TaskError, match=r"length=97 frames: the model supports 4\.\.96"):
        generate(gen, "walk", 97)
    with pytest.raises(TaskError, match="2 lengths for 1 texts"):
        generate(gen, ["walk"], [40, 40])
    bad = tiny_generator()
    bad.text_model = str(tmp_path)  # a folder without config.json
    with pytest.raises(TextEncoderError, match="not a transformers model"):
        generate(bad, "walk", 40)


def test_trajectory_features_decode_to_the_trajectory(gen):
    t = np.arange(40) / 20.0
    traj = np.stack([3 + 1.0 * t, 4 + 0.5 * np.sin(t), 0.9 + 0.02 * np.cos(6 * t)], 1)
    origin, yaw = canonical_transform(traj)
    canon = rotate_z(traj - origin, yaw)
    np.testing.assert_allclose(canon[0, :2], 0.0, atol=1e-12)
    far = canon[np.linalg.norm(canon[:, :2], axis=1) > 0.05][0]
    assert abs(far[0]) < 1e-9 and far[1] > 0  # initial travel along +y
    feats = trajectory_features(canon, gen.tokenizer.mean.numpy(), 48)
    assert feats.shape == (48, 263)
    np.testing.assert_allclose(feats[40:], np.tile(gen.tokenizer.mean.numpy(), (8, 1)))
    pelvis = gen.tokenizer.representation.decode(feats[:40])[:, 0]
    np.testing.assert_allclose(pelvis, canon, atol=1e-5)
    np.testing.assert_allclose(rotate_z(pelvis, -yaw) + origin, traj, atol=1e-5)


def test_travel_heading_faces_where_the_pelvis_goes(gen):
    """heading="travel" turns the root along a circular walk (1.2 m/s): the decoded facing
    frame has the direction of travel within 3 degrees of +z (forward) on every frame after
    the smoothing window, the pelvis still decodes to the trajectory, and "none" keeps root
    rotation 0 (the body would slide sideways)."""
    from msq.representation.h3d263 import recover_root
    from msq.rotation import qrot

    t = np.arange(120) / 20.0
    traj = np.stack([2 * np.cos(0.6 * t), 2 * np.sin(0.6 * t), 0.9 + 0 * t], 1)
    origin, yaw = canonical_transform(traj)
    canon = rotate_z(traj - origin, yaw)
    mean = gen.tokenizer.mean.numpy()
    feats = trajectory_features(canon, mean, 120, "travel", 20.0)
    quat, pos = recover_root(feats.astype(np.float64))
    p = zup_to_yup(canon)
    np.testing.assert_allclose(pos, p, atol=1e-5)
    travel = np.diff(p, axis=0) * np.array([1.0, 0.0, 1.0])
    fwd = qrot(quat[:-1], travel / np.linalg.norm(travel, axis=1, keepdims=True))
    angle = np.degrees(np.arctan2(fwd[:, 0], fwd[:, 2]))
    assert np.abs(angle[5:]).max() < 3.0, np.abs(angle[5:]).max()
    # channel 0 holds half-angles: the root turns 0.6 rad/s x 5.95 s = 204.6 degrees in all
    assert 195.0 < abs(np.degrees(2 * feats[:120, 0].sum())) < 206.0
    still = trajectory_features(canon, mean, 120, "none", 20.0)
    assert np.all(still[:, 0] == 0.0)
    np.testing.assert_allclose(recover_root(still.astype(np.float64))[1], p, atol=1e-5)
    with pytest.raises(TaskError, match=r"heading='sideways': expected one of \['travel'"):
        trajectory_features(canon, mean, 120, "sideways")


def test_control_fixes_the_trajectory_tokens(gen):
    t = np.arange(48) / 20.0
    traj = np.stack([1.0 + 1.2 * t, 2.0 + 0.3 * t, np.full_like(t, 0.9)], 1)
    motion, err = control(gen, traj, "a person walks", seed=1, pelvis_tokens="encode",
                          foot_fit_iters=0)
    origin, yaw = canonical_transform(traj)
    feats = trajectory_features(rotate_z(traj - origin, yaw), gen.tokenizer.mean.numpy(), 48)
    want = encode_ids(gen, feats)
    assert motion.meta["ids"][0] == want[0][0].tolist()        # scale 1 is the trajectory's
    assert motion.meta["ids"][1:] != [w[0].tolist() for w in want[1:]]  # the rest generated
    assert "pelvis_fit_cm" not in motion.meta
    # the default fits the pelvis tokens to the path (msq.tasks.token_fit): those ids are
    # fixed instead, and their MSQ(1, 1) path is closer than the encoder's
    # (a walk round a quarter circle, which the encoder's ids follow less well than a line; the
    # shipped tokenizer's fit: tests/msq/test_token_fit.py)
    angle = np.linspace(0.0, np.pi / 2, 80)
    arc = np.stack([3.0 * np.cos(angle), 3.0 * np.sin(angle), np.full(80, 0.95)], 1)
    o, y = canonical_transform(arc)
    arc_feats = trajectory_features(rotate_z(arc - o, y), gen.tokenizer.mean.numpy(), 80)
    fitted, _ = control(gen, arc, "a person walks", seed=1, foot_fit_iters=0)
    fit = fit_pelvis_ids(gen.tokenizer, arc_feats, root_path(torch.from_numpy(arc_feats)))
    assert fitted.meta["ids"][0] == fit.ids.tolist() != encode_ids(gen, arc_feats)[0][0].tolist()
    before, after = fitted.meta["pelvis_fit_cm"]
    assert after == pytest.approx(fit.fitted_error_m * 100) and after < before
    # root="tokens": the root the fixed pelvis tokens decode to carries the generated pose, and
    # its error is the tokens-alone figure the meta reports
    own, own_err = control(gen, arc, "a person walks", seed=1, root="tokens", foot_fit_iters=0)
    assert own.meta["ids"] == fitted.meta["ids"]
    assert own_err == pytest.approx(fitted.meta["tokens_pelvis_error_cm"], rel=1e-6)
    assert own_err == pytest.approx(
        np.linalg.norm(own.joints[:, 0] - arc, axis=1).mean() * 100, rel=1e-4)
    assert motion.num_frames == 48 and motion.fps == 20.0
    # the error is measured in the asked frame, on the returned motion
    assert err == pytest.approx(np.linalg.norm(motion.joints[:, 0] - traj, axis=1).mean() * 100,
                                rel=1e-4, abs=1e-3)
    # root="trajectory" (default) writes the asked heading and ground path back: the pelvis
    # follows the path in x, y to float precision and only its (generated) height differs,
    # while the random model's tokens alone decode to a root far from it
    xy = np.linalg.norm(motion.joints[:, 0, :2] - traj[:, :2], axis=1)
    assert xy.max() < 1e-4 and motion.meta["generated_pelvis_error_cm"] > 5.0
    assert err == pytest.approx(np.abs(motion.joints[:, 0, 2] - traj[:, 2]).mean() * 100,
                                rel=1e-3, abs=1e-3)
    kept, err_kept = control(gen, traj, "a person walks", seed=1, root="generated",
                             pelvis_tokens="encode", foot_fit_iters=0)
    assert kept.meta["ids"] == motion.meta["ids"]                     # the same sample
    assert err_kept == pytest.approx(motion.meta["generated_pelvis_error_cm"], rel=1e-6)
    assert err_kept == pytest.approx(
        np.linalg.norm(kept.joints[:, 0] - traj, axis=1).mean() * 100, rel=1e-4)
    # the pose about the root is the generated one in both (same local joints, frame 10)
    local = [m.joints[10] - m.joints[10, :1] for m in (motion, kept)]
    assert np.linalg.norm(local[0], axis=1).sum() == pytest.approx(
        np.linalg.norm(local[1], axis=1).sum(), rel=1e-4)
    with pytest.raises(TaskError, match=r"root='pelvis': expected one of \['generated'"):
        control(gen, traj, root="pelvis")
    with pytest.raises(TaskError, match=r"pelvis_tokens='best': expected one of \['fit'"):
        control(gen, traj, pelvis_tokens="best")
    with pytest.raises(TaskError, match=r"fit_iters=-2: expected a whole number"):
        control(gen, traj, fit_iters=-2)


@pytest.mark.parametrize("traj, message", [
    (np.zeros((40, 2)), r"expected a numeric \(T, 3\) array"),
    (np.full((40, 3), np.nan), "NaN or inf at frame 0"),
    (np.stack([np.linspace(0, 300, 40), np.zeros(40), np.full(40, 90.0)], 1),
     "probably in cm or mm"),
    (np.stack([np.linspace(0, 10, 40), np.zeros(40), np.full(40, 0.9)], 1),   # 5.1 m/s
     r"asks for 5\.1 m/s over frames \d+-\d+ .*run at up to about 4 m/s"),
    (np.stack([np.linspace(0, 1, 40), np.zeros(40), np.zeros(40)], 1),      # a ground path
     r"median height of 0\.00 m; expected 0\.05-2\.5 m"),
    (np.stack([np.r_[np.zeros(20), np.full(20, 2.0)], np.zeros(40), np.full(40, 0.9)], 1),
     r"jumps 2\.00 m between frames 19 and 20 \(40\.0 m/s"),
    (np.stack([np.linspace(0, 10, 200), np.zeros(200), np.full(200, 0.9)], 1),
     r"trajectory length=200 frames: the model supports 4\.\.96"),
])
def test_control_bad_trajectories(gen, traj, message):
    with pytest.raises(TaskError, match=message):
        control(gen, traj)


def test_temporal_masks_cover_whole_tokens():
    kept = kept_frames(60, "prefix")
    assert kept.sum() == 18 and kept[:18].all()
    assert kept_frames(60, "suffix")[-18:].all() and kept_frames(60, "suffix").sum() == 18
    both = kept_frames(60, "inbetween")
    assert both[:9].all() and both[-9:].all() and both.sum() == 18
    fixed = temporal_fixed_mask(kept, [5, 15], 4)  # window 60 frames: 12 and 4 frames a token
    assert fixed[0].tolist() == [[True, False, False, False, False]]
    assert fixed[1][0].tolist() == [True] * 4 + [False] * 11  # [16, 20) straddles frame 18


@pytest.mark.parametrize("mode", ["prefix", "suffix", "inbetween"])
def test_inpaint_keeps_the_source_tokens(gen, source, mode):
    motion, feats, src_ids, rec = source
    out, err = inpaint(gen, motion, mode, text="a person walks", seed=2)
    kept = kept_frames(len(feats), mode)
    fixed = temporal_fixed_mask(kept, [i.shape[1] for i in src_ids], 4)
    assert out.num_frames == len(feats)
    n_fixed = 0
    for got, want, f in zip(out.meta["ids"], src_ids, fixed, strict=True):
        got = torch.tensor(got)
        assert torch.equal(got[f[0]], want[0][f[0]])
        n_fixed += int(f.sum())
    assert out.meta["fixed"] == [int(f.sum()) for f in fixed] and n_fixed > 0
    assert np.isfinite(err) and err == out.meta["kept_error_mm"]
    # the output keeps the given frames as given; the tokens' own drift is reported beside
    kept_src = gen.tokenizer.representation.decode(feats)[kept]  # the source, canonical frame
    np.testing.assert_allclose(out.joints[kept], kept_src, atol=1e-4)
    assert err < 0.5 < out.meta["tokens_kept_error_mm"]
    raw, raw_err = inpaint(gen, motion, mode, text="a person walks", seed=2, keep_given=False)
    assert raw_err == pytest.approx(out.meta["tokens_kept_error_mm"])
    # the tokens that are not the source's are fitted to the kept part: closer than sampled
    # (msq.tasks.token_fit; the shipped tokenizer's figures: tests/msq/test_token_fit.py), and
    # with no fitting steps the tokens are the sampled ones
    assert out.meta["tokens_kept_error_mm"] < out.meta["sampled_kept_error_mm"]
    assert np.isfinite(out.meta["tokenizer_kept_error_mm"])
    unfit, unfit_err = inpaint(gen, motion, mode, text="a person walks", seed=2,
                               keep_given=False, fit_iters=0)
    assert unfit_err == pytest.approx(out.meta["sampled_kept_error_mm"])
    assert out.meta["seam_step_mm"] < 4 * out.meta["median_step_mm"] + 20.0
    if mode == "prefix":  # frames under fixed tokens of every scale decode near the source
        # (not exactly: the decoder's receptive field, about 9 latent steps each way, reaches
        # from frame 0 into the regenerated tokens after frame 18, and the random model's
        # tokens there differ from seed to seed, so the absolute bound is on the median)
        inner = []
        for s in (0, 1, 2):
            j = inpaint(gen, motion, mode, text="a person walks", seed=s,
                        keep_given=False)[0].joints
            near = np.linalg.norm(j[:8] - rec[:8], axis=-1).mean() * 1000
            far = np.linalg.norm(j[30:] - rec[30:], axis=-1).mean() * 1000
            assert near < far / 5, (s, near, far)
            inner.append(near)
        assert np.median(inner) < 40.0, inner


def test_inpaint_upper_body_keeps_the_pelvis_scale(gen, source):
    motion, feats, src_ids, _ = source
    out, _ = inpaint(gen, motion, "upper", seed=0)
    assert out.meta["fixed"] == [src_ids[0].shape[1], 0, 0, 0, 0, 0]
    assert out.meta["ids"][0] == src_ids[0][0].tolist()   # zeroing the upper body left scale 1


def test_inpaint_lower_body_keeps_pelvis_and_torso_scales(gen, source):
    motion, feats, src_ids, _ = source
    out, err = inpaint(gen, motion, "lower", seed=0)
    assert out.meta["fixed"] == [src_ids[0].shape[1], src_ids[1].shape[1], 0, 0, 0, 0]
    # zeroing the legs leaves the pelvis and pelvis+torso encoders' inputs, so their ids
    assert out.meta["ids"][0] == src_ids[0][0].tolist()
    assert out.meta["ids"][1] == src_ids[1][0].tolist()
    assert np.isfinite(err)


def test_inpaint_bad_masks_and_rates(gen, source):
    motion = source[0]
    with pytest.raises(TaskError, match="keeps no token"):
        inpaint(gen, motion, "prefix", keep=0.01)
    with pytest.raises(TaskError, match="keeps every token"):
        inpaint(gen, motion, "inbetween", keep=0.999)
    with pytest.raises(TaskError, match="strictly between 0 and 1"):
        inpaint(gen, motion, "suffix", keep=1.0)
    with pytest.raises(TaskError, match="expected one of"):
        inpaint(gen, motion, "middle")
    with pytest.raises(TaskError, match="at 30 fps; the model expects 20 fps"):
        inpaint(gen, walk_motion(61, fps=30.0), "prefix")
    with pytest.raises(TaskError, match=r"fit_iters=-1: expected a whole number of fitting"):
        inpaint(gen, motion, "prefix", fit_iters=-1)
    with pytest.raises(TaskError, match=r"fit_iters=2.5: expected a whole number"):
        inpaint(gen, motion, "prefix", fit_iters=2.5)
    with pytest.raises(TaskError, match=r"fit_reg=nan: expected a finite weight >= 0"):
        inpaint(gen, motion, "prefix", fit_reg=float("nan"))


def test_edit_needs_an_edit_bundle_and_keeps_the_length(gen, source):
    with pytest.raises(TaskError, match="trained for task 't2m'"):
        edit(gen, source[0], "raise the arms")
    editor = tiny_generator("edit")
    out = edit(editor, source[0], "raise the arms")
    assert out.num_frames == len(source[1]) and out.meta["steps"] == 1
    assert out.meta["source_ids"] == [i[0].tolist() for i in source[2]]
    fast = walk_motion(91, fps=30.0)  # 3 s at 30 fps -> resampled to 61 frames at 20 fps
    out30 = edit(editor, fast, "walk faster")
    assert out30.fps == 20.0 and out30.num_frames == 60
    assert out30.meta["resampled_from_fps"] == 30.0
    with pytest.raises(TaskError, match="is empty"):
        edit(editor, source[0], "")


def test_edit_remask_keeps_source_tokens_and_residual_adds_the_change(source):
    motion, feats, src_ids, rec = source
    editor = tiny_generator("edit")
    part = edit(editor, motion, "raise the arms", remask=0.3, seed=4)
    kept = 0
    g = torch.Generator().manual_seed(4)
    for got, want in zip(part.meta["ids"], src_ids, strict=True):
        fixed = (torch.rand(want.shape, generator=g) >= 0.3)[0, : len(got)]
        got = torch.tensor(got)
        assert torch.equal(got[fixed], want[0][: len(got)][fixed])
        kept += int(fixed.sum())
    assert kept > 0
    res = edit(editor, motion, "raise the arms", remask=0.3, seed=4, residual=True)
    rep = editor.tokenizer.representation
    own = rep.decode(decode_features(editor, src_ids, [len(feats)])[0].numpy())
    np.testing.assert_allclose(res.joints, rep.decode(feats) + part.joints - own, atol=1e-4)
    with pytest.raises(TaskError, match="remask=0: expected the fraction"):
        edit(editor, motion, "raise the arms", remask=0.0)


def test_frames_to_tokens_covers_the_flagged_spans():
    from msq.tasks.common import frames_to_tokens

    flags = np.zeros(48, bool)
    flags[20:24] = True                                   # frames 20-23 of a 48-frame window
    masks = frames_to_tokens(flags, [4, 12], 48, margin=0)
    assert masks[0].tolist() == [False, True, False, False]   # 12 frames a token: token 1
    assert np.flatnonzero(masks[1]).tolist() == [5]           # 4 frames a token: token 5
    grown = frames_to_tokens(flags, [12], 48, margin=1)[0]
    assert np.flatnonzero(grown).tolist() == [4, 5, 6]
    assert not frames_to_tokens(np.zeros(48, bool), [4, 12], 48)[1].any()


def test_control_batch_with_given_heading_and_redraw(gen):
    """A facing asked frame by frame is what the root decodes to (root=trajectory writes it
    back); the batch draws different samples; the frame hook sees motions in the asked frame
    and its flagged frames are drawn again while the pelvis tokens stay."""
    from msq.tasks.control import control_batch

    t = np.arange(48) / 20.0
    traj = np.stack([1.0 + 0.8 * t, 2.0 + 0.0 * t, np.full_like(t, 0.9)], 1)
    yaw = np.linspace(0.0, np.pi / 2, 48)             # turns a quarter turn while walking +x
    seen = []

    def hook(motions, round_):
        seen.append([m.joints.copy() for m in motions])
        flags = np.zeros(48, bool)
        flags[10:20] = True
        return [flags, None]

    # the hook sees the motions as sampled; the foot fit runs after its last round (off here,
    # so that what it saw can be compared with what comes back)
    out = control_batch(gen, traj, "a person walks", num=2, seed=3, heading=yaw,
                        redraw_frames=hook, foot_fit_iters=0)
    assert len(out) == 2 and out[0].meta["ids"][0] == out[1].meta["ids"][0]
    assert out[0].meta["ids"][1:] != out[1].meta["ids"][1:]
    j = out[0].joints
    right = j[:, 2, :2] - j[:, 1, :2]                 # l_hip -> r_hip
    facing = np.arctan2(-np.cross([0, 0, 1], np.c_[right, np.zeros(48)])[:, 0],
                        np.cross([0, 0, 1], np.c_[right, np.zeros(48)])[:, 1])
    err = np.abs((facing - yaw + np.pi) % (2 * np.pi) - np.pi)
    assert np.degrees(np.median(err)) < 25.0, np.degrees(err)
    assert np.linalg.norm(j[:, 0, :2] - traj[:, :2], axis=1).max() < 1e-4
    assert len(seen) == 1 and np.linalg.norm(seen[0][0][:, 0, :2] - traj[:, :2], axis=1).max() \
        < 1e-4                                        # the hook saw the asked frame
    assert not np.allclose(seen[0][0], out[0].joints)  # sample 0 was redrawn
    np.testing.assert_allclose(seen[0][1], out[1].joints, atol=1e-6)  # sample 1 was not
    with pytest.raises(TaskError, match="expected 48 finite yaw angles"):
        control_batch(gen, traj, heading=np.zeros(10))


def test_inpaint_fit_under_inference_mode_and_on_joints66(source):
    """The kept-part fit needs autograd: it runs when the caller samples under
    torch.inference_mode; a joints66 bundle (no h3d263 joint formulas) keeps its sampled
    tokens and says so (meta fit_iters 0)."""
    from msq.tokenizer import MSQTokenizer
    from msq.transformer import MaskedTransformer, TransformerConfig
    from msq.transformer_io import Generator
    from msq_hsi.paths import CHECKOUT

    motion = source[0]
    gen = tiny_generator()
    with torch.inference_mode():
        out, _ = inpaint(gen, motion, "suffix", text="a person walks", seed=2)
    assert out.meta["fit_iters"] == 100
    assert out.meta["tokens_kept_error_mm"] < out.meta["sampled_kept_error_mm"]
    torch.manual_seed(0)
    tok = MSQTokenizer.from_pretrained(CHECKOUT / "checkpoints" / "msq-joints66")
    cfg = TransformerConfig(codebook_sizes=tok.codebook_sizes, width=32, depth=1, heads=2,
                            ff_mult=2, dropout=0.0, max_steps=MAX_STEPS)
    j66 = Generator(MaskedTransformer(cfg).eval(), tok, None, None,
                    {"task": "t2m", "fps": tok.fps})
    out, err = inpaint(j66, motion.resample(tok.fps), "prefix", seed=0)
    assert out.meta["fit_iters"] == 0 and np.isfinite(err)
    assert out.meta["tokens_kept_error_mm"] == out.meta["sampled_kept_error_mm"]
