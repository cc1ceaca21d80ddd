"""The experimental bundle `checkpoints/msq-t2m-gestures`: its tokenizer is
`msq-h3d263-gestures`, and it raises the arms higher than the default bundle on a prompt the
default one answers with the arms at rest (its CARD: hands at 1.05-1.06 m against 0.93)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

REPO = Path(__file__).resolve().parents[2]


def _wrist_max(bundle: str, text: str, seeds: range) -> float:
    from msq.tasks.generate import generate
    from msq.transformer_io import load_generator

    gen = load_generator(REPO / "checkpoints" / bundle)
    tops = []
    for seed in seeds:  # the prompt suite's settings: K=5, guidance 4
        joints = generate(gen, [text], 120, cfg_scale=4.0, seed=seed)[0].joints
        tops.append(float(joints[:, [20, 21], 2].max() - joints[:, [7, 8, 10, 11], 2].min()))
    return float(np.mean(tops))


def test_the_bundle_carries_the_gestures_tokenizer():
    from msq.tokenizer import MSQTokenizer
    from msq.train.tokens import tokenizer_digest

    a = MSQTokenizer.from_pretrained(REPO / "checkpoints/msq-t2m-gestures/tokenizer")
    b = MSQTokenizer.from_pretrained(REPO / "checkpoints/msq-h3d263-gestures")
    assert tokenizer_digest(a) == tokenizer_digest(b)


def test_it_raises_the_arms_higher_than_the_default_bundle():
    torch.set_num_threads(1)
    text = "a person raises both arms above the head"
    new = _wrist_max("msq-t2m-gestures", text, range(3))
    old = _wrist_max("msq-t2m", text, range(3))
    assert new > old + 0.05, (new, old)
