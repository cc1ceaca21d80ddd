"""MSQ tokenizer: shapes and token counts, Algorithm 1 invariants, padding independence,
checkpoints, bad input, presets/representations, and a small overfitting run."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf

from msq.axes import yup_to_zup
from msq.checkpoint import CheckpointError
from msq.kinematics import forward_kinematics
from msq.representation import get_representation
from msq.rotation import qmul, qyaw
from msq.scales import get_scale_preset
from msq.skeleton import JOINT_INDEX, NUM_JOINTS, canonical_offsets
from msq.tokenizer import (
    MSQTokenizer,
    TokenizerConfig,
    TokenizerError,
    tokenizer_config,
)
from msq.tokenizer_modules import batch_interpolation, interpolate, interpolation_matrix
from msq_hsi.paths import config_dir

SMALL = dict(width=32, latent_dim=16)


def walk(frames: int, fps: float = 20.0, speed: float = 1.2, stride_hz: float = 1.0,
         turn: float = 0.3) -> np.ndarray:
    """A generated walk (joints `(frames, 22, 3)`, z-up): FK of the canonical body with swinging
    hips, knees and arms, a slowly turning, bobbing pelvis."""
    t = np.arange(frames) / fps
    phase = 2 * np.pi * stride_hz * t
    q = np.zeros((frames, NUM_JOINTS, 4))
    q[..., 0] = 1.0
    heading = turn * t
    q[:, 0] = qmul(qyaw(heading, axis=1), qyaw(0.05 * np.sin(2 * phase), 0))
    for name, sign in (("l_hip", 1.0), ("r_hip", -1.0)):
        q[:, JOINT_INDEX[name]] = qyaw(sign * 0.5 * np.sin(phase), 0)
    for name, shift in (("l_knee", 0.0), ("r_knee", np.pi)):
        q[:, JOINT_INDEX[name]] = qyaw(0.6 * np.clip(np.sin(phase + shift), 0, None), 0)
    for name, sign in (("l_shoulder", -1.0), ("r_shoulder", 1.0)):
        q[:, JOINT_INDEX[name]] = qyaw(sign * 0.4 * np.sin(phase), 0)
    root = np.stack([np.cumsum(speed * np.sin(heading)) / fps,
                     0.9 + 0.02 * np.cos(2 * phase),
                     np.cumsum(speed * np.cos(heading)) / fps], -1)
    return yup_to_zup(forward_kinematics(q, root, canonical_offsets())).astype(np.float32)


@pytest.fixture(scope="module")
def model() -> MSQTokenizer:
    torch.manual_seed(0)
    return MSQTokenizer(**SMALL).eval()


def _batch(lengths, dim=263, seed=0):
    g = torch.Generator().manual_seed(seed)
    x = torch.randn(len(lengths), max(lengths), dim, generator=g)
    return x, torch.tensor(lengths)


# ---- shapes --------------------------------------------------------------------------------


@pytest.mark.parametrize("frames", [4, 5, 17, 64, 196, 250])
def test_token_counts_follow_the_real_length(model, frames):
    preset = model.preset
    x = np.random.default_rng(frames).normal(size=(frames, 263)).astype(np.float32)
    ids = model.encode(x)  # unbatched array in -> 1-D ids out
    assert [tuple(i.shape) for i in ids] == [(n,) for n in preset.token_counts(frames)]
    assert all(i.dtype == torch.int64 and (i >= 0).all() and (i < 1000).all() for i in ids)
    assert model.decode(ids).shape == (4 * preset.latent_steps(frames), 263)
    assert model.decode(ids, lengths=[frames]).shape == (frames, 263)


def test_batched_ids_are_padded_with_minus_one(model):
    x, lengths = _batch([196, 37, 9])
    ids = model.encode(x, lengths)
    counts = [model.preset.token_counts(int(t)) for t in lengths]
    assert counts[0] == [16, 24, 32, 40, 49, 49]  # DESIGN.md's table for 196 frames
    for s, i in enumerate(ids):
        assert i.shape == (3, counts[0][s])
        for b in range(3):
            assert (i[b, : counts[b][s]] >= 0).all() and (i[b, counts[b][s]:] == -1).all()
    out = model.decode(ids, lengths=lengths)
    assert out.shape == (3, 196, 263) and (out[1, 37:] == 0).all()


@pytest.mark.parametrize("preset", ["2", "4", "6", "8"])
@pytest.mark.parametrize("rep", ["h3d263", "joints66"])
def test_every_preset_and_representation(preset, rep):
    torch.manual_seed(1)
    m = MSQTokenizer(representation=rep, scales=preset, **SMALL)
    channels = m.preset.channels(m.representation)
    assert len(m.encoders) == len(m.quantizers) == len(get_scale_preset(preset))
    assert [e.conv_in.in_channels for e in m.encoders] == [len(c) for c in channels]
    assert m.fps == {"h3d263": 20.0, "joints66": 30.0}[rep]
    x, lengths = _batch([40, 23], dim=m.dim)
    out = m(x, lengths)
    assert out.recon.shape == x.shape and torch.isfinite(out.loss)
    assert [i.shape[1] for i in out.ids] == m.preset.token_counts(40)


# ---- Algorithm 1 -----------------------------------------------------------------------------


def test_interpolation_matches_torch_and_uses_real_lengths_only():
    x = torch.randn(1, 5, 12)
    area = torch.nn.functional.interpolate(x, size=4, mode="area")
    assert torch.allclose(x @ interpolation_matrix(12, 4).T, area, atol=1e-6)
    lin = torch.nn.functional.interpolate(x, size=29, mode="linear", align_corners=False)
    assert torch.allclose(x @ interpolation_matrix(12, 29).T, lin, atol=1e-5)
    assert torch.allclose(interpolation_matrix(49, 16).sum(1), torch.ones(16))
    w = batch_interpolation([12, 7], [4, 3], 12, 4)
    assert (w[1, :, 7:] == 0).all() and (w[1, 3:] == 0).all()
    assert torch.allclose(interpolate(x.transpose(1, 2), w[:1]), area.transpose(1, 2), atol=1e-6)


def test_algorithm1_invariants_and_decode_of_encode(model):
    x, lengths = _batch([64, 41])
    with torch.no_grad():
        out = model(x, lengths)
    # f_S is the sum of the upsampled quantized residuals, and each f_s adds exactly one of them
    f_all, _, _ = model.latent_from_ids(out.ids, lengths=lengths)
    assert torch.allclose(f_all, out.sums[-1], atol=1e-6)
    prev = torch.zeros_like(out.sums[0])
    for s in range(model.num_scales):
        step, _, _ = model.latent_from_ids(out.ids, scales=[s], lengths=lengths)
        assert torch.allclose(out.sums[s] - prev, step, atol=1e-5)
        prev = out.sums[s]
    # z_s and f_s are zero on padded latent steps
    assert out.latent_lengths.tolist() == [16, 11]
    assert (out.latents[0][1, 11:] == 0).all() and (out.sums[-1][1, 11:] == 0).all()
    # decode(encode(x)) is forward's reconstruction (bit-exact here: same ops on the same shapes)
    ids = model.encode(x, lengths)
    assert all(torch.equal(a, b) for a, b in zip(ids, out.ids, strict=True))
    assert torch.equal(model.decode(ids, lengths=lengths), out.recon)


def test_partial_decoding(model):
    x, lengths = _batch([64])
    with torch.no_grad():
        out = model(x, lengths)
        for s in range(1, model.num_scales + 1):  # MSQ(1, s) decodes f_s
            want = model.denormalize(model.decode_latent(out.sums[s - 1], lengths))
            assert torch.allclose(model.decode(out.ids, scales=range(s)), want, atol=1e-5)
        without = [s for s in range(model.num_scales) if s != 0]  # "without scale 1"
        f = out.sums[-1] - out.sums[0]
        want = model.denormalize(model.decode_latent(f, lengths))
        assert torch.allclose(model.decode(out.ids, scales=without), want, atol=1e-5)
    with pytest.raises(TokenizerError, match="non-empty subset of 0...5"):
        model.decode(out.ids, scales=[6])


def test_padded_positions_never_influence_real_ones():
    torch.manual_seed(3)
    m = MSQTokenizer(**SMALL, velocity_weight=0.5, partial_weight=0.5).train()
    x, lengths = _batch([64, 37, 9, 4])
    noisy = x.clone()
    for b, t in enumerate(lengths.tolist()):
        noisy[b, t:] = torch.randn(64 - t, 263) * 1e3
    noisy[3, 10] = float("nan")
    noisy[2, 20] = float("inf")
    runs = []
    for feats in (x, noisy):
        m.zero_grad()
        out = m(feats, lengths)
        out.loss.backward()
        runs.append((out, [p.grad.clone() for p in m.parameters()]))
    (a, ga), (b, gb) = runs
    assert torch.equal(a.loss, b.loss) and torch.equal(a.recon, b.recon)
    assert all(torch.equal(i, j) for i, j in zip(a.ids, b.ids, strict=True))
    assert all(torch.equal(i, j) for i, j in zip(ga, gb, strict=True))
    # and a motion alone gives what it gives inside a padded batch
    m.eval()
    alone = m.encode(x[1, :37])
    batch = m.encode(noisy, lengths)
    for s, ids in enumerate(alone):
        assert torch.equal(ids, batch[s][1, : len(ids)])
    rec_alone = m.decode(alone, lengths=[37])
    assert torch.allclose(rec_alone, m.decode(batch, lengths=lengths)[1, :37], atol=1e-5)


def test_loss_terms():
    torch.manual_seed(4)
    x, lengths = _batch([32, 20])
    base = MSQTokenizer(**SMALL)
    out = base(x, lengths)
    assert set(out.losses) == {"recon", "commit"}
    assert torch.allclose(out.loss, out.losses["recon"] + 0.1 * out.losses["commit"])
    full = MSQTokenizer(**SMALL, recon_loss="smooth_l1", partial_weight=1.0, velocity_weight=1.0)
    out = full(x, lengths)
    assert set(out.losses) == {"recon", "commit", "partial", "velocity"}
    assert all(torch.isfinite(v) and v > 0 for v in out.losses.values())
    with pytest.raises(TokenizerError, match="recon_loss must be one of"):
        MSQTokenizer(**SMALL, recon_loss="l3")
    with pytest.raises(TokenizerError, match="scale_levels has 2 entries; the scale preset '6'"):
        MSQTokenizer(**SMALL, scale_levels=[[8, 5, 5, 5]] * 2)
    mixed = MSQTokenizer(**SMALL, scales="2", scale_levels=[[8, 6, 5], [8, 8, 8, 5, 5, 5]])
    assert mixed.codebook_sizes == [240, 64000]
    ids = mixed.encode(x, lengths)
    assert int(ids[1].max()) < 64000 and mixed.decode(ids, lengths=lengths).shape == x.shape


def test_root_weight_scales_only_the_pelvis_channels():
    """rec with root_weight w equals the plain rec plus (w - 1) x the pelvis channels' share,
    computed by hand from the reconstruction; the weights are not saved with the model."""
    torch.manual_seed(5)
    x, lengths = _batch([32, 20])
    plain = MSQTokenizer(**SMALL).eval()
    heavy = MSQTokenizer(**SMALL, root_weight=4.0).eval()
    heavy.load_state_dict(plain.state_dict())
    pelvis = torch.from_numpy(plain.representation.channels([0]))
    assert pelvis.tolist() == [0, 1, 2, 3, 193, 194, 195]  # root velocities, height, pelvis vel
    with torch.no_grad():
        a, b = plain(x, lengths), heavy(x, lengths)
        frames = torch.arange(x.shape[1])[None] < lengths[:, None]
        err = (plain.normalize(a.recon) - plain.normalize(x)).abs()[frames]  # (N, D)
    share = err[:, pelvis].sum() / err.numel()
    assert torch.allclose(b.losses["recon"], a.losses["recon"] + 3.0 * share, rtol=1e-5)
    assert "channel_weight" not in heavy.state_dict()


def test_drift_term_is_the_running_sum_of_the_integrated_channels_error():
    """h3d263 decodes the heading and the root position by summing channels 0-2 over time, so a
    constant per-frame bias costs more the longer the window while an alternating error of the
    same size cancels: the drift term is their running sum's mean |.| in raw units, by hand."""
    model = MSQTokenizer(**SMALL, drift_weight=1.0)
    assert model.representation.integrated_channels == (0, 1, 2)
    model.set_normalization(torch.zeros(263), torch.full((263,), 2.0))
    t = 8
    target = torch.zeros(1, t, 263)
    frames = torch.ones(1, t, dtype=torch.bool)
    bias = target.clone()
    bias[..., 0] = 0.5                      # normalised 0.5 = 1.0 raw per frame on the yaw
    alt = target.clone()
    alt[..., 1] = 0.5 * (-1.0) ** torch.arange(t)  # +-1.0 raw on the x velocity
    off_channel = target.clone()
    off_channel[..., 4:] = 0.5              # not an integrated channel
    # running sums 1, 2, ..., 8 on one of three channels: mean (36 / 8) / 3
    assert model._drift(bias, target, frames).item() == pytest.approx(36 / 8 / 3)
    # 1, 0, 1, 0, ...: mean (4 / 8) / 3
    assert model._drift(alt, target, frames).item() == pytest.approx(4 / 8 / 3)
    assert model._drift(off_channel, target, frames).item() == 0.0
    half = frames.clone()
    half[:, 4:] = False                     # padding adds nothing to the sums
    assert model._drift(bias, target, half).item() == pytest.approx(10 / 4 / 3)
    x, lengths = _batch([32, 20])
    assert "drift" in model(x, lengths).losses
    assert "drift" not in MSQTokenizer(**SMALL).eval()(x, lengths).losses
    j66 = MSQTokenizer(**SMALL, representation="joints66", drift_weight=1.0)
    assert "drift" not in j66(*_batch([32, 20], dim=66)).losses  # nothing integrated there


def test_root_relative_model_space():
    """joints66 with root_relative: the normalised input of a walk moved across the room
    differs only in the pelvis channels, raw features survive normalize -> denormalize, decode
    returns raw (absolute) positions, and h3d263 refuses it."""
    torch.manual_seed(7)
    joints = walk(64, fps=30.0)
    rel = MSQTokenizer(**SMALL, representation="joints66", root_relative=True).eval()
    rel.set_normalization(np.zeros(66), np.full(66, 0.5))
    feats = torch.from_numpy(joints.reshape(64, 66))
    moved = feats + torch.tensor([2.5, -1.0, 0.0]).repeat(22)
    a, b = rel.normalize(feats), rel.normalize(moved)
    pelvis = torch.arange(66) < 3
    assert torch.allclose(a[:, ~pelvis], b[:, ~pelvis], atol=1e-5)
    assert torch.allclose(b[:, 0] - a[:, 0], torch.full((64,), 5.0), atol=1e-5)
    assert torch.allclose(rel.denormalize(a), feats, atol=1e-6)
    plain = MSQTokenizer(**SMALL, representation="joints66").eval()
    plain.set_normalization(np.zeros(66), np.full(66, 0.5))
    assert not torch.allclose(plain.normalize(feats)[:, ~pelvis],
                              plain.normalize(moved)[:, ~pelvis])
    # decode goes back through the inverse: the raw output is the inverse of the model-space one
    ids = rel.encode(feats)
    f, lengths, _ = rel.latent_from_ids(ids)
    with torch.no_grad():
        model_out = rel.decode_latent(f, lengths) * rel.std + rel.mean
    assert torch.allclose(rel.decode(ids), rel.representation.from_root_relative(model_out[0]),
                          atol=1e-6)
    with pytest.raises(TokenizerError, match="root_relative=true needs .*got 'h3d263'"):
        MSQTokenizer(**SMALL, root_relative=True)


# ---- gradients through the residual quantizer -------------------------------------------------


def test_finer_scales_do_not_cancel_the_coarse_gradient():
    """Residual FSQ as in residual VQ: each scale quantizes `z_s - sg(f_{s-1})`. Without the
    stop-gradient, straight-through rounding makes every finer residual subtract the coarser
    scales' contribution again (f_s ~ z_s), so the coarse encoders learn little from the
    reconstruction and their codebooks collapse. With it, what reaches z_1 through the final sum
    is exactly what reaches it through its own quantized term."""
    torch.manual_seed(5)
    model = MSQTokenizer(**SMALL)
    n = torch.tensor([16, 10])
    zs = [torch.randn(2, 16, SMALL["latent_dim"], requires_grad=True) for _ in model.encoders]
    _, sums, _ = model.quantize(zs, n)
    w = torch.randn_like(sums[-1])
    via_all = torch.autograd.grad((sums[-1] * w).sum(), zs[0], retain_graph=True)[0]
    via_own = torch.autograd.grad((sums[0] * w).sum(), zs[0])[0]
    assert float(via_own.abs().sum()) > 1e-3
    assert torch.allclose(via_all, via_own, atol=1e-6)


# ---- config and checkpoints --------------------------------------------------------------------



def test_reconstruction_reaches_every_scale_encoder():
    """With straight-through rounding, a residual `z_s - f_{s-1}` that is not detached cancels
    the coarser scales' gradient (f_s ~ z_s), and only the last encoder learns from the
    reconstruction; the coarse codebooks then collapse. Every encoder must get recon gradient."""
    torch.manual_seed(5)
    x, lengths = _batch([64, 40])
    model = MSQTokenizer(**SMALL)
    model(x, lengths).losses["recon"].backward()
    for s, enc in enumerate(model.encoders):
        grad = sum(float(p.grad.abs().sum()) for p in enc.parameters() if p.grad is not None)
        assert grad > 1e-3, f"encoder of scale {s} gets no reconstruction gradient"

def test_yaml_matches_the_dataclass_and_default_size():
    yaml_cfg = OmegaConf.load(config_dir() / "tokenizer" / "default.yaml")
    merged = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(TokenizerConfig), yaml_cfg))
    assert merged == TokenizerConfig()
    assert tokenizer_config(["tokenizer.width=48", "tokenizer.scales=4"]).width == 48
    params = MSQTokenizer().num_parameters()
    assert 300_000 <= params <= 2_000_000  # trainable on 2 CPU cores; < 20 MB checkpoint


def test_save_load_round_trip_is_bit_exact(tmp_path):
    torch.manual_seed(5)
    m = MSQTokenizer(scales="4", **SMALL).eval()
    m.set_normalization(np.linspace(-1, 1, 263), np.linspace(0.5, 2, 263))
    m.save_pretrained(tmp_path / "ckpt")
    files = sorted(p.name for p in (tmp_path / "ckpt").iterdir())
    assert files == ["config.json", "model.safetensors"]  # no temporaries left behind
    assert (tmp_path / "ckpt" / "model.safetensors").stat().st_size < 20e6
    back = MSQTokenizer.from_pretrained(tmp_path / "ckpt")
    assert back.config == m.config and back.preset == m.preset and not back.training
    assert back.source.endswith("config.json")
    x, lengths = _batch([50, 30])
    ids_a, ids_b = m.encode(x, lengths), back.encode(x, lengths)
    assert all(torch.equal(a, b) for a, b in zip(ids_a, ids_b, strict=True))
    assert torch.equal(m.decode(ids_a, lengths=lengths), back.decode(ids_b, lengths=lengths))
    assert torch.equal(m(x, lengths).loss, back(x, lengths).loss)
    assert torch.equal(back.std, m.std)
    # a preset from a user YAML file travels inside the checkpoint
    custom = tmp_path / "three.yaml"
    custom.write_text("ref_frames: 196\nscales:\n  - {parts: [pelvis, legs], ref_tokens: 12}\n"
                      "  - {parts: [all], ref_tokens: 30}\n  - {parts: [all], ref_tokens: 49}\n")
    MSQTokenizer(scales=str(custom), **SMALL).save_pretrained(tmp_path / "custom")
    custom.unlink()
    loaded = MSQTokenizer.from_pretrained(tmp_path / "custom")
    assert loaded.config.scales == "three" and loaded.preset.token_counts(196) == [12, 30, 49]


@pytest.fixture
def saved(tmp_path) -> Path:
    torch.manual_seed(6)
    return MSQTokenizer(**SMALL).save_pretrained(tmp_path / "ckpt")


def _edit_config(folder: Path, edit) -> None:
    path = folder / "config.json"
    data = json.loads(path.read_text())
    edit(data)
    path.write_text(json.dumps(data))


def test_bad_input_errors(saved):
    m = MSQTokenizer.from_pretrained(saved)
    where = str(saved / "config.json")
    with pytest.raises(TokenizerError, match=r"expects \(T, 263\)") as err:
        m.encode(np.zeros((40, 66), np.float32))
    assert where in str(err.value) and "h3d263" in str(err.value)
    with pytest.raises(TokenizerError, match="needs at least 4 frames") as err:
        m.encode(np.zeros((3, 263), np.float32))
    assert where in str(err.value)
    with pytest.raises(TokenizerError, match="motion 1 has 2 frame"):
        m.encode(torch.zeros(2, 40, 263), lengths=[40, 2])
    bad = np.zeros((40, 263), np.float32)
    bad[7, 100] = np.nan
    with pytest.raises(TokenizerError, match="NaN/inf .*frame 7, channel 100") as err:
        m.encode(bad)
    assert where in str(err.value)
    with pytest.raises(TokenizerError, match="expected ids for 6 scales"):
        m.decode(m.encode(np.zeros((40, 263)))[:3])
    counts = r"\[3, 5, 7, 8, 10, 10\] do not match \[5, 7, 10, 12, 15, 15\]"
    with pytest.raises(TokenizerError, match=counts):
        m.decode(m.encode(np.zeros((40, 263))), lengths=[60])


def test_checkpoint_errors(saved):
    config, weights = saved / "config.json", saved / "model.safetensors"
    _edit_config(saved, lambda d: d["config"].update(width=48))
    with pytest.raises(CheckpointError) as err:
        MSQTokenizer.from_pretrained(saved)
    msg = str(err.value)
    assert str(weights) in msg and str(config) in msg and "width=48" in msg
    want = "'encoders.0.conv_in.weight' has shape (32, 7, 3) but the config expects (48, 7, 3)"
    assert want in msg
    _edit_config(saved, lambda d: d["config"].update(width=32))
    MSQTokenizer.from_pretrained(saved)  # fixed again

    data = weights.read_bytes()
    weights.write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match="unreadable or truncated safetensors") as err:
        MSQTokenizer.from_pretrained(saved)
    assert str(weights) in str(err.value) and "float32 tensors" in str(err.value)
    weights.write_bytes(data)

    def unknown_preset(d):
        d["config"]["scales"] = "7"
        del d["scale_preset"]

    _edit_config(saved, unknown_preset)
    with pytest.raises(CheckpointError, match=r"unknown scale preset '7': expected one of") as err:
        MSQTokenizer.from_pretrained(saved)
    assert str(config) in str(err.value) and "['2', '4', '6', '8']" in str(err.value)
    with pytest.raises(Exception, match="unknown scale preset '7'"):
        MSQTokenizer(scales="7")
    config.write_text("{not json")
    with pytest.raises(CheckpointError, match="not a readable JSON"):
        MSQTokenizer.from_pretrained(saved)
    config.unlink()
    with pytest.raises(FileNotFoundError, match="config.json"):
        MSQTokenizer.from_pretrained(saved)


# ---- learning ----------------------------------------------------------------------------------


def test_overfits_a_few_walks():
    """250 Adam steps on four generated walks of 29-41 frames (h3d263, 20 fps, padded batch): the
    feature error and the root-relative joint error after decoding to joints both fall by a large
    factor; the global MPJPE falls less (h3d263 integrates root velocities, so small velocity
    errors accumulate along the path). About 10 s on one thread of a busy 2-core machine."""
    torch.manual_seed(0)
    rep = get_representation("h3d263")
    specs = [(41, 1.2, 1.0, 0.3), (37, 0.8, 0.8, -0.4), (33, 1.5, 1.3, 0.0), (29, 1.0, 0.9, 0.8)]
    feats = [rep.encode(walk(f, speed=s, stride_hz=h, turn=t)) for f, s, h, t in specs]
    lengths = torch.tensor([len(f) for f in feats])
    x = torch.zeros(len(feats), int(lengths.max()), 263)
    for b, f in enumerate(feats):
        x[b, : len(f)] = torch.from_numpy(f)
    stacked = np.concatenate(feats)
    m = MSQTokenizer(width=32, depth=1, latent_dim=16)
    m.set_normalization(stacked.mean(0), stacked.std(0), eps=0.05)

    def errors() -> tuple[float, float, float]:
        rec = m.decode(m.encode(x, lengths), lengths=lengths).numpy()
        feat = np.mean([np.abs((rec[b, :n] - feats[b]) / m.std.numpy()).mean()
                        for b, n in enumerate(lengths.tolist())])
        diff = [rep.decode(rec[b, :n]) - rep.decode(feats[b])
                for b, n in enumerate(lengths.tolist())]
        glob = np.mean([np.linalg.norm(d, axis=-1).mean() for d in diff])
        local = np.mean([np.linalg.norm(d - d[:, :1], axis=-1).mean() for d in diff])
        return float(feat), float(glob), float(local)

    before = errors()
    opt = torch.optim.Adam(m.parameters(), lr=5e-3, foreach=True)
    start = time.perf_counter()
    # one thread: these tensors are small, and on a busy 2-core machine (tests running in
    # parallel) two spinning OpenMP threads per process made each step ~8x slower
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        for _ in range(250):
            opt.zero_grad()
            m(x, lengths).loss.backward()
            opt.step()
    finally:
        torch.set_num_threads(threads)
    after = errors()
    print(f"feature L1 {before[0]:.3f} -> {after[0]:.3f}; MPJPE global {before[1] * 1e3:.0f} -> "
          f"{after[1] * 1e3:.0f} mm, root-relative {before[2] * 1e3:.0f} -> {after[2] * 1e3:.0f} "
          f"mm; {time.perf_counter() - start:.1f} s")
    assert after[0] < before[0] / 5 and after[2] < before[2] / 4 and after[1] < before[1] / 3
