"""Generator bundle: bit-identical round trip, and one specific error per kind of bad folder."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import torch

from msq.checkpoint import CheckpointError, MissingCheckpointFile
from msq.length import LengthConfig, LengthEstimator
from msq.tokenizer import MSQTokenizer
from msq.transformer import MaskedTransformer, TransformerConfig
from msq.transformer_io import Generator, load_generator, save_generator

REPO = Path(__file__).resolve().parents[2]


def _gen(codebooks: list[int] | None = None, length: bool = True) -> Generator:
    torch.manual_seed(0)
    tok = MSQTokenizer(representation="joints66", scales="2", width=8, depth=1)
    cfg = TransformerConfig(codebook_sizes=codebooks or tok.codebook_sizes, width=16, depth=1,
                            heads=2, text_dim=12)
    est = LengthEstimator(LengthConfig(text_dim=12, hidden=8)) if length else None
    return Generator(MaskedTransformer(cfg), tok, est, "/some/clip", {"task": "t2m", "fps": 30.0})


@pytest.fixture()
def bundle(tmp_path: Path) -> tuple[Generator, Path]:
    gen = _gen()
    return gen, save_generator(tmp_path / "g", gen)


def _equal(a: torch.nn.Module, b: torch.nn.Module) -> bool:
    sa, sb = a.state_dict(), b.state_dict()
    return sa.keys() == sb.keys() and all(torch.equal(sa[k], sb[k]) for k in sa)


def test_round_trip_is_bit_identical(bundle) -> None:
    gen, path = bundle
    back = load_generator(path)
    assert _equal(gen.transformer, back.transformer) and _equal(gen.length, back.length)
    assert _equal(gen.tokenizer, back.tokenizer)
    assert back.transformer.config == gen.transformer.config
    assert back.length.config == gen.length.config
    assert back.text_model == "/some/clip" and back.meta == {"task": "t2m", "fps": 30.0}
    assert not back.transformer.training and not back.length.training
    ids = [torch.zeros(1, 3, dtype=torch.long)] * back.transformer.num_scales
    gen.transformer.eval()
    assert all(torch.equal(x, y) for x, y in zip(gen.transformer(ids), back.transformer(ids),
                                                  strict=True))
    # saving again over the folder without a length estimator drops its weights file
    save_generator(path, Generator(gen.transformer, gen.tokenizer))
    assert load_generator(path).length is None and not (path / "length.safetensors").exists()


def test_real_tokenizer_bundle(tmp_path: Path) -> None:
    tok = MSQTokenizer.from_pretrained(REPO / "checkpoints/msq-h3d263")
    tf = MaskedTransformer(TransformerConfig(codebook_sizes=tok.codebook_sizes, width=16,
                                             depth=1, heads=2))
    back = load_generator(save_generator(tmp_path / "g", Generator(tf, tok)))
    assert _equal(tok, back.tokenizer) and back.tokenizer.fps == 20.0


@pytest.mark.parametrize("name", ["config.json", "model.safetensors", "length.safetensors",
                                  "tokenizer"])
def test_missing_files(bundle, name: str) -> None:
    _, path = bundle
    target = path / name
    shutil.rmtree(target) if target.is_dir() else target.unlink()
    with pytest.raises(MissingCheckpointFile, match=name):
        load_generator(path)


def test_truncated_weights(bundle) -> None:
    _, path = bundle
    w = path / "model.safetensors"
    w.write_bytes(w.read_bytes()[:500])
    with pytest.raises(CheckpointError, match=r"model\.safetensors: unreadable or truncated"):
        load_generator(path)


def test_config_weights_mismatch(bundle) -> None:
    _, path = bundle
    cfg = json.loads((path / "config.json").read_text())
    cfg["transformer"]["width"] = 32
    (path / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(CheckpointError, match=r"model\.safetensors does not match .*config\.json"
                                              r".*has shape"):
        load_generator(path)


def test_bad_config(bundle) -> None:
    _, path = bundle
    cfg_path = path / "config.json"
    cfg_path.write_text("{not json")
    with pytest.raises(CheckpointError, match="not a readable JSON"):
        load_generator(path)
    cfg_path.write_text(json.dumps({"format": "msq-tokenizer"}))
    with pytest.raises(CheckpointError, match='"format": "msq-generator"'):
        load_generator(path)
    cfg_path.write_text(json.dumps({"format": "msq-generator", "transformer": {"wdth": 3}}))
    with pytest.raises(CheckpointError, match="unknown transformer config keys"):
        load_generator(path)


def test_codebook_sizes_must_match(tmp_path: Path) -> None:
    gen = _gen()
    with pytest.raises(ValueError, match="codebook sizes"):
        save_generator(tmp_path / "x", Generator(_gen([7, 7]).transformer, gen.tokenizer))
    # a folder whose tokenizer was swapped for one with other codebooks
    path = save_generator(tmp_path / "g", gen)
    other = MSQTokenizer(representation="joints66", scales="2", width=8, depth=1,
                         levels=[5, 5, 5])
    shutil.rmtree(path / "tokenizer")
    other.save_pretrained(path / "tokenizer")
    with pytest.raises(CheckpointError, match=r"tokenizer codebook sizes \[125, 125\] differ"):
        load_generator(path)
