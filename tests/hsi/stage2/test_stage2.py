"""Stage 2 in scenes on a small `hsi synth` set: the training pairs put each crop in its motion's
start frame (the map's foot channels lie along the canonical feet's paths), the trainer exports a
bundle with its scene encoder that resumes exactly, the scene tokens reach the logits, and
`generator=scene` runs in the pipeline (free path, planned path, text-only fallback) and
refuses what it cannot use."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from hsi.stage2.data import scene_pairs
from hsi.stage2.train import TrainConfig, train
from msq.transformer_io import load_generator


@pytest.fixture(scope="module")
def synth(tmp_path_factory):
    from hsi.synth.crops import build_cache
    from hsi.synth.dataset import small_dataset

    root = small_dataset(tmp_path_factory.mktemp("synth") / "d", seed=5, n_scenes=2,
                         per_scene=3, workers=1)
    crops = build_cache(root, "all", root / "crops", crops=1, jitter=True, workers=1,
                        progress=False)
    return root, crops


@pytest.fixture(scope="module")
def base():
    return load_generator("checkpoints/msq-t2m")


def test_pairs_put_the_crop_in_the_start_frame(synth, base, tmp_path):
    from hsi.synth.humanise import SynthDataset
    from msq.motion import Motion

    root, crops = synth
    pairs = scene_pairs(crops, str(root), base.tokenizer, tmp_path)
    files = sorted(crops.glob("*.npz"))
    assert pairs.num_clips == len(files) and len(pairs) == 2 * len(files)   # two sentences each
    data = {s.annotation.motion_id: s for s in SynthDataset(root, "all")}
    rep = base.tokenizer.representation
    for c, name in enumerate(pairs.names):
        s = data[name.rsplit("_", 1)[0]]
        j = Motion(s.motion.joints, s.motion.fps).resample(base.tokenizer.fps).joints
        can = rep.canonicalize(j)
        xyz = pairs.arrays["xyz"][c].astype(np.float32)
        for channel, joint in ((1, 10), (2, 11)):    # the feet touch the floor points
            near = pairs.arrays["gt"][c][:, channel].astype(np.float32) > 0.95  # within 0.26 m
            assert near.sum() > 10
            d = np.linalg.norm(xyz[near][:, None] - can[None, :, joint], axis=-1).min(1)
            # the crop's points went through the motion's own move (the scale is the body's,
            # about 1; float16 storage adds millimetres)
            assert d.max() < 0.26 * 1.25 + 0.01, (name, d.max())
        # and ids are the motion's own tokens
        ids = [t[c][t[c] >= 0] for t in pairs.tokens.ids]
        assert len(ids[-1]) == -(-len(rep.encode(j)) // base.tokenizer.downsample)
    again = scene_pairs(crops, str(root), base.tokenizer, tmp_path)   # from the cache
    np.testing.assert_array_equal(again.arrays["xyz"], pairs.arrays["xyz"])


def test_predicted_maps_are_stage_one_s(synth, base, tmp_path):
    from affordance.data import load_crop
    from affordance.predictor import AffordancePredictor

    root, crops = synth
    pred = AffordancePredictor.from_pretrained("checkpoints/affordance")
    pairs = scene_pairs(crops, str(root), base.tokenizer, tmp_path, pred, "shipped")
    crop = load_crop(sorted(crops.glob("*.npz"))[0])
    want = pred.predict_batch([crop.xyz], [crop.rgb], [crop.texts[0]], [crop.label],
                              geometry=[crop.geometry])[0]
    np.testing.assert_allclose(pairs.arrays["pred"][0].astype(np.float32), want, atol=2e-3)
    b = pairs.batch([0, 1], predicted=[True, False])
    np.testing.assert_allclose(b.amap[0].numpy(), pairs.arrays["pred"][0].astype(np.float32))
    np.testing.assert_allclose(b.amap[1].numpy(), pairs.arrays["gt"][0].astype(np.float32))


@pytest.fixture(scope="module")
def bundle(synth, tmp_path_factory):
    root, crops = synth
    out = tmp_path_factory.mktemp("stage2")
    cfg = TrainConfig(init="checkpoints/msq-t2m", dataset=str(root), data=str(crops),
                      heldout=str(crops), affordance="checkpoints/affordance", out=str(out),
                      steps=4, batch_size=4, eval_every=2, save_every=2, log_every=1,
                      eval_limit=4, threads=2, progress=False, lr=1e-3, warmup=0)
    return cfg, train(cfg)


def test_the_bundle_carries_its_scene_encoder(bundle):
    import affordance.tokens  # noqa: F401

    cfg, folder = bundle
    assert folder.name == "final"
    config = json.loads((folder / "config.json").read_text())
    assert config["meta"]["task"] == "hsi" and config["extras"]["scene"]["kind"] == \
        "affordance.tokens"
    assert config["transformer"]["scene_dim"] == 128
    gen = load_generator(folder)
    assert "scene" in gen.extras
    rows = (folder.parent / "metrics.csv").read_text().splitlines()
    header = rows[0].split(",")
    assert "val_loss_noscene" in header and len(rows) >= 5


def test_the_scene_reaches_the_logits(bundle, synth, base, tmp_path):
    import affordance.tokens  # noqa: F401
    from hsi.stage2.train import SceneNet

    cfg, folder = bundle
    gen = load_generator(folder)
    net = SceneNet(gen.extras["scene"], gen.transformer, gen.length).eval()
    pairs = scene_pairs(synth[1], str(synth[0]), gen.tokenizer, tmp_path)
    b = pairs.batch([0, 2])
    masked = [torch.full_like(t, k) for t, k in zip(b.tokens.ids, gen.transformer.codebook_sizes,
                                                     strict=True)]
    with torch.no_grad():
        a = gen.transformer(masked, net.condition(b))[0]
        b.amap = b.amap.flip(0)          # the other crop's map
        other = gen.transformer(masked, net.condition(b))[0]
        none = gen.transformer(masked, net.condition(b, keep_scene=torch.zeros(2, dtype=bool)))[0]
    assert (a - other).abs().max() > 1e-4
    assert (a - none).abs().max() > 1e-4


def test_training_resumes_exactly(synth, tmp_path):
    from safetensors.torch import load_file

    root, crops = synth
    kw = dict(init="checkpoints/msq-t2m", dataset=str(root), data=str(crops), heldout=None,
              affordance="checkpoints/affordance", steps=4, batch_size=2, save_every=2,
              log_every=1, threads=1, progress=False, data_limit=4)
    straight = train(TrainConfig(out=str(tmp_path / "a"), **kw))
    train(TrainConfig(out=str(tmp_path / "b"), stop_at=2, **kw))
    resumed = train(TrainConfig(out=str(tmp_path / "b"), **kw))
    a, b = load_file(straight / "model.safetensors"), load_file(resumed / "model.safetensors")
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    sa, sb = load_file(straight / "scene.safetensors"), load_file(resumed / "scene.safetensors")
    assert all(torch.equal(sa[k], sb[k]) for k in sa)


def _request(folder, **kw):
    from hsi.pipeline import PipelineConfig, run

    settings = dict(scene="demo:living_room", text="sit on the sofa", generator="scene",
                    checkpoint=str(folder), num=2, seed=1, steps=2)
    return run(PipelineConfig(**{**settings, **kw}))


def test_generator_scene_in_the_pipeline(bundle):
    cfg, folder = bundle
    res = _request(folder)
    assert len(res.motions) == 2
    for m in res.motions:
        assert m.meta["generator"] == "scene" and m.meta["scene_source"] == "model"
        start = res.plan.pelvis[0, :2]
        assert np.linalg.norm(m.joints[0, 0, :2] - start) < 0.05     # placed at the start
        assert len(m.joints) == pytest.approx(res.plan.frames * 30 / res.plan.fps, abs=3)
    followed = _request(folder, follow="plan", num=1)
    m = followed.motions[0]
    assert m.meta["follow"] == "plan"
    back = m.resample(followed.plan.fps).joints[:, 0, :2]           # the plan's frame rate
    t = min(len(back), followed.plan.frames)
    # root=trajectory writes the planned ground path back: the pelvis is on it
    assert np.abs(back[:t] - followed.plan.pelvis[:t, :2]).max() < 0.02


def test_free_text_falls_back_and_says_so(bundle):
    cfg, folder = bundle
    res = _request(folder, text="a person waves with the right hand", num=1)
    assert res.grounding.action == "free"
    assert "text only" in res.motions[0].meta["fallback"]


def test_what_generator_scene_refuses(bundle):
    from hsi.generators import GeneratorError

    cfg, folder = bundle
    with pytest.raises(GeneratorError, match="not affordance=none"):
        _request(folder, affordance="none")
    with pytest.raises(GeneratorError, match="'t2m' bundle without a scene encoder"):
        _request("checkpoints/msq-t2m")
    from hsi.pipeline import PipelineError

    with pytest.raises(PipelineError, match="follow='path'"):
        _request(folder, follow="path")


def test_a_bundle_with_another_tokenizer_is_refused_naming_both(bundle, tmp_path):
    import shutil

    from hsi.generators import GeneratorError

    cfg, folder = bundle
    swapped = tmp_path / "swapped"
    shutil.copytree(folder, swapped)
    shutil.rmtree(swapped / "tokenizer")
    shutil.copytree("checkpoints/msq-joints66", swapped / "tokenizer")
    with pytest.raises(GeneratorError, match=r"trained for the tokenizer h3d263 at 20 fps.*"
                                             r"holds joints66 at 30 fps"):
        _request(swapped)


def test_a_crop_without_the_target_is_refused(bundle):
    from hsi.generators import GeneratorError

    cfg, folder = bundle
    with pytest.raises(GeneratorError, match="crop holds no point of the target"):
        _request(folder, crop_size=0.6)   # a square around the middle of a 2-3.5 m path


def test_hsi_evaluate_scores_generator_scene(bundle, synth, tmp_path):
    from hsi.evaluate.cmd import evaluate
    from hsi.evaluate.run import EvaluateConfig, read_records

    cfg, folder = bundle
    tab = evaluate(EvaluateConfig(data=str(synth[0]), out=str(tmp_path / "ev"), split="all",
                                  generator="scene", cases=4, samples=1, retrieval=False,
                                  worst=0, progress=False, apd_cases=0, real=False,
                                  pipeline={"steps": 2, "checkpoint": str(folder)}))
    recs = [r for r in read_records(tmp_path / "ev" / "cases.jsonl") if r["row"] == "scene"]
    assert len(recs) == 4
    ok = [r for r in recs if r["ok"]]
    assert ok and tab["rows"]["scene"]["all"]["cases"] == 4
    assert np.mean([r["goal_distance"] for r in ok]) == pytest.approx(
        tab["rows"]["scene"]["all"]["goal_distance"], abs=1e-3)


def test_guidance_on_the_scene_alone(bundle):
    from hsi.pipeline import PipelineError

    cfg, folder = bundle
    both = _request(folder, num=1)                       # the scene generator's default
    scene = _request(folder, num=1, guide="scene")
    assert scene.motions[0].meta["guide"] == "scene" and both.motions[0].meta["guide"] == "all"
    # the reference pass keeps the text: another guided distribution, other tokens
    assert scene.motions[0].meta["ids"] != both.motions[0].meta["ids"]
    with pytest.raises(PipelineError, match="guide='both'"):
        _request(folder, guide="both")
