"""affordance.model and affordance.predictor: shapes, the text reaches the map, a tiny problem
is learned, checkpoints round-trip, and bad inputs are refused before any work."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from affordance.geometry import Geometry
from affordance.maps import MapStats
from affordance.model import AffordanceConfig, AffordanceNet, predict, training_loss
from affordance.predictor import (
    AffordanceInputError,
    AffordancePredictor,
    CropResampleWarning,
    check_crop,
)
from msq.checkpoint import CheckpointError

N = 2048


def _batch(b: int = 2, seed: int = 0, n: int = N):
    rng = np.random.default_rng(seed)
    xyz = (rng.random((b, n, 3)) * [4, 4, 1] - [2, 2, 0]).astype(np.float32)
    geo = Geometry.stack([Geometry.of(x) for x in xyz]).tensors()
    return {"xyz": torch.from_numpy(xyz), "rgb": torch.rand(b, n, 3),
            "label": torch.randint(0, 41, (b, n)), "geo": geo,
            "sentence": torch.randn(b, 384), "words": torch.randn(b, 5, 384),
            "words_mask": torch.ones(b, 5, dtype=torch.bool)}


def test_shapes_and_the_text_matters():
    torch.manual_seed(0)
    net = AffordanceNet(AffordanceConfig(text_drop=0.0)).eval()
    for p in net.parameters():   # FiLM starts at identity: move it off so text can act
        p.data += 0.05 * torch.randn_like(p)
    b = _batch()
    out = predict(net, b["xyz"], b["rgb"], b["geo"], b["sentence"], b["words"],
                  b["words_mask"], b["label"])
    assert out.shape == (2, N, 6) and torch.isfinite(out).all()
    other = predict(net, b["xyz"], b["rgb"], b["geo"], b["sentence"].flip(0),
                    b["words"].flip(0), b["words_mask"], b["label"])
    assert (out - other).abs().mean() > 1e-3                      # another sentence, another map
    blind = [predict(net, b["xyz"], b["rgb"], b["geo"], s, w, b["words_mask"], b["label"],
                     text=False) for s, w in ((b["sentence"], b["words"]),
                                              (b["sentence"].flip(0), b["words"].flip(0)))]
    torch.testing.assert_close(blind[0], blind[1])                 # text withheld: no effect


@pytest.mark.parametrize("objective", ["regression", "diffusion"])
def test_a_tiny_problem_is_learned(objective):
    """The map is the height of each point (channel c: z * (c + 1) / 6): learnable from the
    input alone; 60 steps on 1024-point crops lower the loss by more than half."""
    torch.manual_seed(0)
    cfg = AffordanceConfig(objective=objective, text_drop=0.0, diffusion_steps=20,
                           sample_steps=4)
    net = AffordanceNet(cfg)
    b = _batch(2, seed=1, n=1024)
    b["map"] = (b["xyz"][..., 2:3] * torch.arange(1, 7) / 6 - 0.3) * 3
    gen = torch.Generator().manual_seed(0)
    opt = torch.optim.AdamW(net.parameters(), lr=3e-3)
    losses = []
    for _ in range(60):
        loss = training_loss(net, b, gen)["loss"]
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(float(loss))
    assert np.mean(losses[-10:]) < 0.5 * np.mean(losses[:5]), (losses[:5], losses[-10:])
    pred = predict(net.eval(), b["xyz"], b["rgb"], b["geo"], b["sentence"], b["words"],
                   b["words_mask"], b["label"])
    assert float(((pred - b["map"]) ** 2).mean()) < float((b["map"] ** 2).mean())


def test_checkpoint_round_trip_and_refusals(tmp_path):
    torch.manual_seed(0)
    net = AffordanceNet(AffordanceConfig())
    stats = MapStats(np.full(6, 0.5, np.float32), np.full(6, 0.2, np.float32))
    folder = AffordancePredictor(net, stats, meta={"note": "test"}).save_pretrained(tmp_path / "m")
    back = AffordancePredictor.from_pretrained(folder)
    assert back.meta == {"note": "test"} and back.stats.std.tolist() == stats.std.tolist()
    for a, b in zip(net.state_dict().values(), back.net.state_dict().values(), strict=True):
        assert torch.equal(a, b)
    with pytest.raises(CheckpointError, match="msq-affordance.*msq-tokenizer"):
        AffordancePredictor.from_pretrained("checkpoints/msq-h3d263")
    cfg = json.loads((folder / "config.json").read_text())
    cfg["map_stats"]["std"] = [0.0] * 6
    (folder / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(CheckpointError, match="map_stats"):
        AffordancePredictor.from_pretrained(folder)


def test_bad_crops_are_refused_or_resampled():
    xyz = np.random.default_rng(0).random((8192, 3)).astype(np.float32)
    rgb = np.full((8192, 3), 0.5, np.float32)
    with pytest.raises(AffordanceInputError, match="NaN or inf at point 7"):
        bad = xyz.copy()
        bad[7, 1] = np.nan
        check_crop(bad, rgb)
    with pytest.raises(AffordanceInputError, match="look like 0-255: divide by 255"):
        check_crop(xyz, rgb * 255)
    with pytest.raises(AffordanceInputError, match="at least 1024 are needed"):
        check_crop(xyz[:500], rgb[:500])
    with pytest.warns(CropResampleWarning, match="3000 points; resampled to 8192"):
        x, c, lab = check_crop(xyz[:3000], rgb[:3000], np.arange(3000))
    assert x.shape == (8192, 3) and set(lab.tolist()) == set(range(3000))
    torch.manual_seed(0)
    model = AffordancePredictor(AffordanceNet(AffordanceConfig()),
                                MapStats(np.zeros(6, np.float32), np.ones(6, np.float32)))
    with pytest.raises(AffordanceInputError, match="instruction 0 is empty"):
        model.predict_batch([xyz], [rgb], ["  "], [np.zeros(8192, int)])
    with pytest.raises(AffordanceInputError, match="pass labels"):
        model.predict_batch([xyz], [rgb], ["sit on the chair"])
