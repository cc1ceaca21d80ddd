"""`hsi affordance`: the map file of a grounded sentence in a demo room (an untrained model: the
plumbing, not the quality) and its picture; bad settings fail before any work."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from affordance.maps import MapStats
from affordance.model import AffordanceConfig, AffordanceNet
from affordance.predictor import AffordancePredictor
from hsi.cli import main


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    torch.manual_seed(0)
    stats = MapStats(np.full(6, 0.4, np.float32), np.full(6, 0.2, np.float32))
    return AffordancePredictor(AffordanceNet(AffordanceConfig()), stats).save_pretrained(
        tmp_path_factory.mktemp("aff") / "model")


def test_map_file_and_picture(model, tmp_path, capsys):
    out, png = tmp_path / "m ap.npz", tmp_path / "map.png"
    assert main(["affordance", "scene=demo:bedroom", "text=lie down on the bed",
                 f"checkpoint={model}", f"out={out}", f"render={png}"]) == 0
    said = capsys.readouterr().out
    assert "understood: lie -> bed (instance 2)" in said and "highest pelvis value" in said
    with np.load(out, allow_pickle=False) as d:
        pts, amap, crop = d["points"], d["map"], d["crop_points"]
        assert pts.shape == (8192, 3) and amap.shape == (8192, 6) and int(d["target"]) == 2
        back = crop @ np.linalg.inv(d["scene_to_crop"])[:3, :3].T + \
            np.linalg.inv(d["scene_to_crop"])[:3, 3]
        np.testing.assert_allclose(back, pts, atol=1e-4)
        assert (amap >= 0).all() and (amap <= 1).all() and (d["instance"] == 2).any()
    import matplotlib.image

    img = matplotlib.image.imread(png)
    assert img.shape[1] > 2 * img.shape[0] and img[..., :3].std() > 0.05


@pytest.mark.parametrize("args, message", [
    (["checkpoint=/nonexistent/model"], "no stage-1 model there"),
    (["out=map.txt"], "expected a .npz file name"),
    (["text=go to the piano"], "names no object"),
])
def test_bad_settings(model, tmp_path, capsys, args, message):
    base = [f"checkpoint={model}", f"out={tmp_path / 'o.npz'}"]
    assert main(["affordance", *base, *args]) == 1
    assert message in capsys.readouterr().err
    assert not (tmp_path / "o.npz").exists()
