"""tools/swap_tokenizer.py: a tokenizer whose decoder alone changed goes into a stage-2 bundle
(every probe motion keeps its ids; `generator=scene` then accepts the bundle), one whose
encoder changed is refused."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import torch

from msq.tokenizer import MSQTokenizer

REPO = Path(__file__).resolve().parents[2]


def _tokenizer(tmp_path: Path, part: str) -> Path:
    tok = MSQTokenizer.from_pretrained(REPO / "checkpoints/msq-t2m/tokenizer")
    with torch.no_grad():
        for name, p in tok.named_parameters():
            if name.startswith(part):
                p.add_(0.01 * torch.randn_like(p))
    return tok.save_pretrained(tmp_path / part)


def _swap(bundle: Path, tokenizer: Path, out: Path, probe: Path):
    return subprocess.run([sys.executable, str(REPO / "tools/swap_tokenizer.py"), "--bundle",
                           str(bundle), "--tokenizer", str(tokenizer), "--probe", str(probe),
                           "--limit", "3", "--out", str(out)], capture_output=True, text=True,
                          cwd=REPO, timeout=300)


@pytest.fixture(scope="module")
def probe(tmp_path_factory, cmu_dir):
    from msq.io import read_motion

    folder = tmp_path_factory.mktemp("probe")
    for name in ("131_01", "19_14", "74_12"):
        read_motion(cmu_dir / f"{name}.bvh").save(folder / f"{name}.npz")
    return folder


def _bundle(out: Path) -> Path:
    """A stage-2 bundle as the trainer exports it, before any step (weights do not matter)."""
    from hsi.stage2.train import TrainConfig, build_net, tokenizer_id
    from msq.transformer_io import Generator, load_generator, save_generator

    base = load_generator(REPO / "checkpoints/msq-t2m")
    net = build_net(base, TrainConfig().tokens)
    meta = {"task": "hsi", "fps": base.tokenizer.fps, "tokenizer": tokenizer_id(base.tokenizer)}
    return save_generator(out, Generator(net.transformer, base.tokenizer, net.length,
                                         base.text_model, meta, {"scene": net.scene}))


def test_a_decoder_only_change_is_swapped_in(tmp_path, probe):
    bundle = _bundle(tmp_path / "bundle")
    proc = _swap(bundle, _tokenizer(tmp_path, "decoder."), tmp_path / "swapped", probe)
    assert proc.returncode == 0, proc.stderr
    assert "3 probe motions: identical ids" in proc.stdout
    import affordance.tokens  # noqa: F401
    from hsi.stage2.generator import scene_bundle

    gen = scene_bundle({"checkpoint": str(tmp_path / "swapped")})   # the check passes
    assert gen.meta["tokenizer_swap"]["ids_identical"] is True
    proc = _swap(bundle, _tokenizer(tmp_path, "encoders."), tmp_path / "bad", probe)
    assert proc.returncode != 0 and "gives other ids" in proc.stderr
    assert not (tmp_path / "bad").exists()
