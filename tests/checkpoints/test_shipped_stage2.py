"""The shipped stage-2 bundle checkpoints/msq-hsi: it loads through generator=scene's checks,
its tokenizer gives the ids of msq-h3d263 (the transformer was trained on those) while its
decoder places scene motions closer to the truth (the CARD's reason for it), and it takes the
person onto the sofa in the demo living room."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import torch

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "tools"))

from measure_placement import errors  # noqa: E402

from hsi.stage2.generator import scene_bundle  # noqa: E402
from msq.motion import Motion  # noqa: E402
from msq.tokenizer import MSQTokenizer  # noqa: E402


@pytest.fixture(scope="module")
def bundle():
    return scene_bundle({"checkpoint": str(REPO / "checkpoints/msq-hsi")})


def test_the_tokens_are_msq_h3d263_s(bundle, cmu_dir):
    from msq.io import read_motion

    base = MSQTokenizer.from_pretrained(REPO / "checkpoints/msq-h3d263")
    assert bundle.meta["task"] == "hsi" and bundle.meta["tokenizer_swap"]["ids_identical"]
    for name in ("131_02", "19_14"):          # real takes neither training run saw
        j = read_motion(cmu_dir / f"{name}.bvh").resample(20.0).joints[:160]
        feats = torch.from_numpy(base.representation.encode(j))[None]
        assert all(torch.equal(a, b) for a, b in zip(base.encode(feats),
                                                     bundle.tokenizer.encode(feats), strict=True))


def test_its_decoder_places_scene_motion_closer(bundle, tmp_path_factory):
    from hsi.synth.dataset import small_dataset
    from hsi.synth.humanise import SynthDataset

    root = small_dataset(tmp_path_factory.mktemp("synth") / "d", seed=11, n_scenes=2,
                         per_scene=6, workers=1)
    base = MSQTokenizer.from_pretrained(REPO / "checkpoints/msq-h3d263")
    last = {"base": [], "tuned": []}
    for s in SynthDataset(root, "all"):
        j = Motion(s.motion.joints, s.motion.fps).resample(20.0).joints
        last["base"].append(errors(base, j)[0][-1])
        last["tuned"].append(errors(bundle.tokenizer, j)[0][-1])
    assert len(last["base"]) >= 8
    # the CARD: 18.2 -> 4.0 cm at the last frame on the 382 held-out motions
    assert np.mean(last["tuned"]) < 0.1 and np.mean(last["tuned"]) < np.mean(last["base"])


def test_it_sits_on_the_sofa(bundle):
    from hsi.pipeline import PipelineConfig, run

    res = run(PipelineConfig(scene="demo:living_room", text="sit on the sofa",
                             generator="scene", num=3, seed=0))
    reached = [s for s in res.scores if s["goal_distance"] < 0.05 and s["contact"] > 0.7]
    assert reached, res.scores
    assert min(m.joints[-1, 0, 2] for m in res.motions) < 0.8      # seated, not standing
