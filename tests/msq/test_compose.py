"""Composition on token ids (temporal / spatial) and the `msq compose` verb end to end.

The CLI tests use a freshly initialised tokenizer saved to a temporary folder: they check the
plumbing (files, rates, shapes, errors), not the quality of a composed motion."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from msq.axes import yup_to_zup
from msq.cli import main as msq_main
from msq.compose import (
    compose_features,
    compose_ids,
    parse_overrides,
    spatial_compose,
    split_index,
    temporal_compose,
)
from msq.config import ConfigError
from msq.motion import Motion
from msq.skeleton import NUM_JOINTS, PARENTS, canonical_offsets
from msq.tokenizer import MSQTokenizer


def _ids(counts, value):
    return [torch.full((n,), value, dtype=torch.int64) for n in counts]


def test_temporal_cut_is_proportional_on_every_scale():
    a, b = _ids([4, 6, 8, 9], 1), _ids([4, 6, 8, 9], 2)
    out = temporal_compose(a, b, at=0.5)
    assert [int((o == 1).sum()) for o in out] == [2, 3, 4, 5]  # 4.5 rounds half up
    assert all((o[: int((o == 1).sum())] == 1).all() for o in out)  # A first, then B
    assert all((o == 2).all() for o in temporal_compose(a, b, at=0.0))
    assert all((o == 1).all() for o in temporal_compose(a, b, at=1.0))
    assert [int((o == 1).sum()) for o in temporal_compose(a, b, at=0.25)] == [1, 2, 2, 2]
    assert split_index(16, 0.5) == 8 and split_index(49, 0.5) == 25


def test_temporal_on_padded_batches_uses_each_motions_count():
    a = [torch.tensor([[1, 1, 1, 1], [1, 1, -1, -1]])]
    b = [torch.tensor([[2, 2, 2, 2], [2, 2, -1, -1]])]
    (out,) = temporal_compose(a, b, at=0.5)
    assert out.tolist() == [[1, 1, 2, 2], [1, 2, -1, -1]]


def test_spatial_takes_coarse_scales_from_a():
    a, b = _ids([2, 3, 4], 1), _ids([2, 3, 4], 2)
    out = spatial_compose(a, b, scale=2)
    assert [int(o[0]) for o in out] == [1, 1, 2]
    out[0][0] = 7  # copies, not views
    assert int(a[0][0]) == 1
    assert compose_ids(a, b, "spatial", scale=0)[0][0] == 2


def test_composition_errors():
    a = _ids([2, 3], 1)
    with pytest.raises(ValueError, match="different token counts"):
        temporal_compose(a, _ids([2, 4], 2))
    with pytest.raises(ValueError, match="ids for 2 scales, B for 3"):
        spatial_compose(a, _ids([2, 3, 4], 2), 1)
    with pytest.raises(ValueError, match=r"fraction in \[0, 1\]"):
        temporal_compose(a, a, at=1.5)
    with pytest.raises(ValueError, match="0..2"):
        spatial_compose(a, a, scale=3)
    with pytest.raises(ValueError, match="mode='sideways'"):
        compose_ids(a, a, "sideways")
    with pytest.raises(ConfigError, match="mode='x'"):
        parse_overrides(["mode=x"])
    with pytest.raises(ConfigError, match="key=value"):
        parse_overrides(["mode"])
    with pytest.raises(ConfigError, match="nosuch"):
        parse_overrides(["nosuch=1"])


def test_compose_features_decodes_a_full_motion():
    torch.manual_seed(0)
    tok = MSQTokenizer(width=32, latent_dim=16).eval()
    rng = np.random.default_rng(0)
    fa, fb = rng.normal(size=(50, 263)), rng.normal(size=(44, 263))
    for mode in ("temporal", "spatial"):
        out = compose_features(tok, fa, fb, mode, at=0.3, scale=2)
        assert out.shape == (44, 263) and torch.isfinite(out).all()
    # composing a motion with itself changes nothing
    same = compose_features(tok, fa, fa, "temporal", at=0.4)
    assert torch.equal(same, tok.decode(tok.encode(fa), lengths=[50]))


def _motion(frames: int, fps: float, shift: float) -> Motion:
    """The canonical rest pose swaying sideways while it glides forward (z-up, on the floor)."""
    rest = np.zeros((NUM_JOINTS, 3))
    for j in range(1, NUM_JOINTS):
        rest[j] = rest[PARENTS[j]] + canonical_offsets()[j]
    t = np.arange(frames) / fps
    joints = np.repeat(rest[None], frames, 0)  # y-up
    joints[..., 0] += 0.05 * np.sin(2 * np.pi * t + shift)[:, None]
    joints[..., 2] += 0.5 * t[:, None]
    zup = yup_to_zup(joints)
    zup[..., 2] -= zup[..., 2].min()
    return Motion(joints=zup.astype(np.float32), fps=fps)


@pytest.mark.parametrize("rep", ["h3d263", "joints66"])
def test_cli_end_to_end(tmp_path, capsys, rep):
    torch.manual_seed(1)
    ckpt = MSQTokenizer(representation=rep, width=32, latent_dim=16).save_pretrained(
        tmp_path / "tok")
    a, b = tmp_path / "a.npz", tmp_path / "b.npz"
    _motion(90, 30.0, 0.0).save(a)
    _motion(75, 60.0, 1.0).save(b)  # another rate: resampled explicitly
    want_fps = {"h3d263": 20.0, "joints66": 30.0}[rep]
    for mode, extra in (("temporal", "at=0.5"), ("spatial", "scale=2")):
        out = tmp_path / f"{mode}.npz"
        args = ["compose", f"a={a}", f"b={b}", f"mode={mode}", extra, f"checkpoint={ckpt}",
                f"out={out}"]
        assert msq_main(args) == 0, capsys.readouterr().err
        motion = Motion.load(out)
        assert motion.fps == want_fps and motion.meta["composed"]["mode"] == mode
        printed = capsys.readouterr().out
        assert "resampling 60 -> " in printed and "cropping both motions" in printed
        # b is 75 frames at 60 fps = 1.23 s; at the tokenizer's rate that is the shorter motion
        frames_b = int(np.floor((74 / 60) * want_fps + 1e-6)) + 1
        assert len(motion) == frames_b - (1 if rep == "h3d263" else 0)


def test_cli_errors(tmp_path, capsys):
    a = _motion(20, 20.0, 0.0).save(tmp_path / "a.npz")
    out = tmp_path / "o.npz"
    assert msq_main(["compose", "a=x.npz", "b=y.npz", f"checkpoint={tmp_path}", f"out={out}"]) == 1
    assert "a=x.npz: motion file not found" in capsys.readouterr().err  # before any loading
    assert msq_main(["compose", f"a={a}", f"b={a}", f"checkpoint={tmp_path}", f"out={out}"]) == 1
    assert "config.json" in capsys.readouterr().err and not out.exists()
    assert msq_main(["compose", "mode=diagonal"]) == 1
    assert "mode='diagonal'" in capsys.readouterr().err
    assert msq_main(["--help"]) == 0
    assert "compose" in capsys.readouterr().out
