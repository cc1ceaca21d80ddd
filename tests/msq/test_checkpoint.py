"""msq.checkpoint, the one model-folder format: round trips, the write order, every refusal
(damaged, truncated, mismatched, foreign folders), the generator bundle's extra modules, and
the shipped checkpoints loading as they are."""

from __future__ import annotations

import hashlib
import json
import struct
from pathlib import Path

import pytest
import torch
from torch import nn

import msq.checkpoint as ckpt
from msq.checkpoint import (
    CheckpointError,
    FolderFormat,
    MissingCheckpointFile,
    load_weights,
    read_config,
    register_module_kind,
    save_pretrained,
)
from msq.eval import Evaluator
from msq.length import LengthConfig, LengthEstimator
from msq.tokenizer import MSQTokenizer
from msq.transformer import MaskedTransformer, TransformerConfig
from msq.transformer_io import Generator, load_generator, save_generator

REPO = Path(__file__).resolve().parents[2]
FMT = FolderFormat("test-net", "test network", "a test folder holds config.json and "
                   "model.safetensors")


class Net(nn.Module):
    def __init__(self, width: int = 4) -> None:
        super().__init__()
        self.lin = nn.Linear(3, width)
        self.register_buffer("scale", torch.arange(width, dtype=torch.float32))


def _filled(width: int = 4) -> Net:
    torch.manual_seed(0)
    return Net(width)


def _data_offset(path: Path) -> int:
    """Where a safetensors file's tensor bytes start (after the 8-byte length and the header)."""
    return 8 + struct.unpack("<Q", path.read_bytes()[:8])[0]


def _overwrite(path: Path, start: int, size: int) -> None:
    data = bytearray(path.read_bytes())
    assert start + size <= len(data)
    data[start:start + size] = b"\xff" * size
    path.write_bytes(bytes(data))


# ---- the generic folder --------------------------------------------------------------------

def test_round_trip_and_config_layout(tmp_path: Path) -> None:
    net = _filled()
    save_pretrained(tmp_path, FMT, {"width": 4, "note": "x"}, {"model": net})
    raw = json.loads((tmp_path / "config.json").read_text())
    assert list(raw)[:2] == ["format", "format_version"] and raw["format"] == "test-net"
    payload = read_config(tmp_path, FMT, known_keys={"width", "note"})
    assert payload["width"] == 4 and payload["note"] == "x"
    back = load_weights(tmp_path, "model", Net(payload["width"]), FMT)
    assert all(torch.equal(a, b) for a, b in zip(net.state_dict().values(),
                                                  back.state_dict().values(), strict=True))


def test_a_save_cut_short_leaves_no_stale_config(tmp_path: Path, monkeypatch) -> None:
    """Weights go first and an old config.json is removed before them: a save that fails
    half-way leaves a folder without config, never one whose config describes other weights."""
    save_pretrained(tmp_path, FMT, {"width": 4}, {"model": _filled(4)})
    order: list[str] = []
    real = ckpt.write_weights

    def spy(path, module, dtype=torch.float32):
        order.append(f"weights, config present: {(tmp_path / 'config.json').exists()}")
        real(path, module, dtype)

    monkeypatch.setattr(ckpt, "write_weights", spy)
    save_pretrained(tmp_path, FMT, {"width": 8}, {"model": _filled(8)})
    assert order == ["weights, config present: False"]

    def broken(path, module, dtype=torch.float32):
        raise OSError("disk full")

    monkeypatch.setattr(ckpt, "write_weights", broken)
    with pytest.raises(OSError, match="disk full"):
        save_pretrained(tmp_path, FMT, {"width": 16}, {"model": _filled(16)})
    with pytest.raises(MissingCheckpointFile, match="config.json"):
        read_config(tmp_path, FMT)


def test_weights_refusals_name_the_file_and_tensor(tmp_path: Path) -> None:
    save_pretrained(tmp_path, FMT, {"width": 4}, {"model": _filled(4)})
    w = tmp_path / "model.safetensors"
    with pytest.raises(CheckpointError, match=r"'lin\.weight' has shape \(4, 3\) but the config "
                                              r"expects \(8, 3\)") as err:
        load_weights(tmp_path, "model", Net(8), FMT, describe="(width=8)")
    assert str(w) in str(err.value) and "(width=8)" in str(err.value)

    class Other(Net):
        def __init__(self) -> None:
            super().__init__()
            self.extra = nn.Linear(1, 1)

    with pytest.raises(CheckpointError, match=r"tensor 'extra\.bias' is missing"):
        load_weights(tmp_path, "model", Other(), FMT)
    small = nn.Module()
    small.lin = nn.Linear(3, 4)
    with pytest.raises(CheckpointError, match=r"unexpected tensor 'scale'"):
        load_weights(tmp_path, "model", small, FMT)
    w.write_bytes(w.read_bytes()[:40])
    with pytest.raises(CheckpointError, match="unreadable or truncated safetensors"):
        load_weights(tmp_path, "model", Net(4), FMT)
    w.unlink()
    with pytest.raises(MissingCheckpointFile, match=r"model\.safetensors.*a test folder holds"):
        load_weights(tmp_path, "model", Net(4), FMT)


def test_config_refusals(tmp_path: Path) -> None:
    cfg = tmp_path / "config.json"
    save_pretrained(tmp_path, FMT, {"width": 4}, {"model": _filled()})
    with pytest.raises(CheckpointError, match=r"unknown keys \['width'\]"):
        read_config(tmp_path, FMT, known_keys={"depth"})
    other = FolderFormat("other-net", "other network", "")
    with pytest.raises(CheckpointError, match=r'"other-net" \(the other network format\); '
                                              r'this folder is "test-net"'):
        read_config(tmp_path, other)
    cfg.write_text(json.dumps({"format": "test-net", "format_version": 2}))
    with pytest.raises(CheckpointError, match="format_version 2; this code reads test-net "
                                              "format_version 1 to 1"):
        read_config(tmp_path, FMT)
    cfg.write_text("[1, 2]")
    with pytest.raises(CheckpointError, match="got a JSON list"):
        read_config(tmp_path, FMT)
    cfg.write_text("{oops")
    with pytest.raises(CheckpointError, match="not a readable JSON file"):
        read_config(tmp_path, FMT)


# ---- the three users -----------------------------------------------------------------------

def test_damaged_tokenizer_weights_are_refused(tmp_path: Path) -> None:
    """4 KB of a tokenizer's weights overwritten by 0xFF read as NaN: refused, naming the
    tensor, instead of a model that generates garbage."""
    path = MSQTokenizer(width=32, latent_dim=16).save_pretrained(tmp_path / "tok")
    w = path / "model.safetensors"
    start = _data_offset(w)
    _overwrite(w, start + (w.stat().st_size - start) // 2, 4096)
    with pytest.raises(CheckpointError, match=r"damaged weights, tensor '[\w.]+' holds \d+ "
                                              r"NaN/inf of \d+ values") as err:
        MSQTokenizer.from_pretrained(path)
    assert str(w) in str(err.value)


def _generator(extras: dict | None = None) -> Generator:
    torch.manual_seed(0)
    tok = MSQTokenizer(representation="joints66", scales="2", width=8, depth=1)
    cfg = TransformerConfig(codebook_sizes=tok.codebook_sizes, width=16, depth=1, heads=2,
                            text_dim=12)
    return Generator(MaskedTransformer(cfg), tok, LengthEstimator(LengthConfig(text_dim=12,
                                                                               hidden=8)),
                     meta={"task": "t2m"}, extras=extras or {})


def test_damaged_generator_weights_and_foreign_folders(tmp_path: Path) -> None:
    path = save_generator(tmp_path / "g", _generator())
    w = path / "length.safetensors"
    _overwrite(w, _data_offset(w), 64)
    with pytest.raises(CheckpointError, match=r"length\.safetensors: damaged weights"):
        load_generator(path)
    tok = MSQTokenizer(representation="joints66", scales="2", width=8, depth=1)
    tok_dir = tok.save_pretrained(tmp_path / "tok")
    # a tokenizer folder where a bundle (or an evaluator) is expected: both formats named
    with pytest.raises(CheckpointError, match=r'"format": "msq-generator" \(the generator '
                                              r'checkpoint format\); this folder is '
                                              r'"msq-tokenizer"'):
        load_generator(tok_dir)
    with pytest.raises(CheckpointError, match=r'"msq-eval".*"msq-tokenizer"'):
        Evaluator.from_pretrained(tok_dir)
    with pytest.raises(CheckpointError, match=r'"msq-tokenizer".*"msq-generator"'):
        MSQTokenizer.from_pretrained(path)


# ---- extra modules -------------------------------------------------------------------------

class SceneEncoder(nn.Module):
    """A stand-in for stage 2's affordance encoder: any module with a kind and a JSON config."""

    module_kind = "testpkg.scene_encoder"

    def __init__(self, points: int, width: int) -> None:
        super().__init__()
        self.points, self.width = points, width
        self.proj = nn.Linear(points, width)

    def config_dict(self) -> dict:
        return {"points": self.points, "width": self.width}


@pytest.fixture()
def scene_kind():
    register_module_kind(SceneEncoder.module_kind, lambda c: SceneEncoder(**c))
    yield SceneEncoder.module_kind
    ckpt._KINDS.pop(SceneEncoder.module_kind, None)


def test_extras_round_trip(tmp_path: Path, scene_kind: str) -> None:
    torch.manual_seed(1)
    enc = SceneEncoder(6, 5)
    path = save_generator(tmp_path / "g", _generator({"scene": enc}))
    cfg = json.loads((path / "config.json").read_text())
    assert cfg["extras"] == {"scene": {"kind": scene_kind, "config": {"points": 6, "width": 5}}}
    back = load_generator(path).extras["scene"]
    assert isinstance(back, SceneEncoder) and not back.training
    assert torch.equal(back.proj.weight, enc.proj.weight)
    # saved again without it: its weights go, and the bundle loads without extras
    save_generator(path, _generator())
    assert not (path / "scene.safetensors").exists() and "extras" not in json.loads(
        (path / "config.json").read_text())
    assert load_generator(path).extras == {}


def test_extras_refusals(tmp_path: Path, scene_kind: str) -> None:
    path = save_generator(tmp_path / "g", _generator({"scene": SceneEncoder(6, 5)}))
    ckpt._KINDS.pop(scene_kind)
    with pytest.raises(CheckpointError) as err:
        load_generator(path)
    msg = str(err.value)
    assert "unknown module kind 'testpkg.scene_encoder'" in msg and "extras['scene']" in msg
    assert "registered kinds:" in msg and "import testpkg" in msg
    register_module_kind(scene_kind, lambda c: SceneEncoder(**c))
    (path / "scene.safetensors").unlink()
    with pytest.raises(MissingCheckpointFile, match=r"scene\.safetensors"):
        load_generator(path)
    with pytest.raises(ValueError, match="needs a `module_kind` attribute"):
        save_generator(tmp_path / "x", _generator({"scene": nn.Linear(2, 2)}))
    with pytest.raises(ValueError, match="must be lower-case"):
        save_generator(tmp_path / "x", _generator({"length": SceneEncoder(2, 2)}))

    class Unregistered(SceneEncoder):
        module_kind = "testpkg.other"

    with pytest.raises(ValueError, match="kind 'testpkg.other' is not registered"):
        save_generator(tmp_path / "x", _generator({"scene": Unregistered(2, 2)}))
    with pytest.raises(ValueError, match="already registered"):
        register_module_kind(scene_kind, lambda c: SceneEncoder(**c))
    with pytest.raises(ValueError, match="'<package>.<name>'"):
        register_module_kind("NoPackage", lambda c: SceneEncoder(**c))


# ---- shipped checkpoints -------------------------------------------------------------------

SHIPPED = {"msq-h3d263": "msq-tokenizer", "msq-joints66": "msq-tokenizer",
           "msq-t2m": "msq-generator", "msq-edit": "msq-generator", "msq-eval": "msq-eval"}


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_shipped_checkpoints_load_as_they_are(name: str) -> None:
    folder = REPO / "checkpoints" / name
    cfg = folder / "config.json"
    before = hashlib.sha256(cfg.read_bytes()).hexdigest()
    raw = json.loads(cfg.read_text())
    assert (raw["format"], raw["format_version"]) == (SHIPPED[name], 1)
    if SHIPPED[name] == "msq-tokenizer":
        model = MSQTokenizer.from_pretrained(folder)
        assert model.config.representation == name.removeprefix("msq-")
    elif SHIPPED[name] == "msq-generator":
        gen = load_generator(folder)
        assert gen.extras == {} and gen.meta["task"] == name.removeprefix("msq-")
    else:
        assert Evaluator.from_pretrained(folder).model.config.embed_dim > 0
    assert hashlib.sha256(cfg.read_bytes()).hexdigest() == before
