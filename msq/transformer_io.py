"""The generator bundle: everything `msq generate` / `msq edit` need, in one folder (no pickle).

    DIR/config.json           {"format": "msq-generator", "transformer": {...}, "length": {...} |
                               null, "text_model": str | null, "meta": {...}}
    DIR/model.safetensors     the MaskedTransformer's float32 weights
    DIR/length.safetensors    the LengthEstimator's weights (when there is one)
    DIR/tokenizer/            the tokenizer (MSQTokenizer.save_pretrained)

Every file is written atomically and config.json last, so a folder never has a config for
weights not yet written. `load_generator` checks each file and raises CheckpointError (or
MissingCheckpointFile) naming the file and what it expected.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import torch
from safetensors import safe_open
from safetensors.torch import save as save_safetensors
from torch import nn

from msq.length import LengthConfig, LengthEstimator
from msq.tokenizer import MSQTokenizer
from msq.tokenizer_io import CheckpointError
from msq.transformer import MaskedTransformer, TransformerConfig
from msq_hsi.atomic import atomic_path, write_atomic

FORMAT = "msq-generator"
CONFIG_NAME = "config.json"
MODEL_NAME = "model.safetensors"
LENGTH_NAME = "length.safetensors"
TOKENIZER_DIR = "tokenizer"

__all__ = ["CheckpointError", "Generator", "MissingCheckpointFile", "load_generator",
           "save_generator"]


class MissingCheckpointFile(CheckpointError, FileNotFoundError):
    """A file the bundle needs is not there."""


@dataclass
class Generator:
    transformer: MaskedTransformer
    tokenizer: MSQTokenizer
    length: LengthEstimator | None = None
    text_model: str | None = None   # local text-encoder folder; None = msq.text default (MiniLM)
    meta: dict = field(default_factory=dict)   # task ("t2m" | "edit"), fps, max_frames, summary


def _write_weights(path: Path, module: nn.Module) -> None:
    tensors = {k: v.detach().to("cpu", torch.float32).contiguous()
               for k, v in module.state_dict().items()}
    with atomic_path(path) as tmp:
        tmp.write_bytes(save_safetensors(tensors, metadata={"format": "pt"}))


def save_generator(directory: str | os.PathLike, gen: Generator) -> Path:
    """Write the bundle into `directory` (created); returns it."""
    directory = Path(directory)
    if list(gen.tokenizer.codebook_sizes) != list(gen.transformer.codebook_sizes):
        raise ValueError(f"tokenizer codebook sizes {gen.tokenizer.codebook_sizes} differ from "
                         f"the transformer's {gen.transformer.codebook_sizes}")
    gen.tokenizer.save_pretrained(directory / TOKENIZER_DIR)
    _write_weights(directory / MODEL_NAME, gen.transformer)
    if gen.length is not None:
        _write_weights(directory / LENGTH_NAME, gen.length)
    else:
        (directory / LENGTH_NAME).unlink(missing_ok=True)
    payload = {"format": FORMAT, "format_version": 1,
               "transformer": gen.transformer.config.to_dict(),
               "length": gen.length.config.to_dict() if gen.length is not None else None,
               "text_model": gen.text_model, "meta": gen.meta,
               "num_parameters": gen.transformer.num_parameters()}
    write_atomic(directory / CONFIG_NAME, json.dumps(payload, indent=2) + "\n")
    return directory


def _need(path: Path, what: str) -> Path:
    if not path.exists():
        raise MissingCheckpointFile(f"generator checkpoint file not found: {path} ({what}); a "
                                    f"bundle holds {CONFIG_NAME}, {MODEL_NAME}, {TOKENIZER_DIR}/ "
                                    f"and, with a length estimator, {LENGTH_NAME}")
    return path


def _load_weights(path: Path, module: nn.Module, cfg_path: Path) -> None:
    expected = module.state_dict()
    try:
        with safe_open(str(path), framework="pt", device="cpu") as fh:
            tensors = {k: fh.get_tensor(k) for k in fh.keys()}  # noqa: SIM118 (not a dict)
    except Exception as err:  # SafetensorError, OSError, ...: a truncated or foreign file
        nbytes = sum(v.numel() * 4 for v in expected.values())
        raise CheckpointError(f"{path}: unreadable or truncated safetensors file ({err}); "
                              f"{cfg_path} expects {len(expected)} float32 tensors, {nbytes} "
                              "bytes of weights") from None
    problems = [f"tensor {k!r} is missing" for k in sorted(set(expected) - set(tensors))]
    problems += [f"unexpected tensor {k!r}" for k in sorted(set(tensors) - set(expected))]
    problems += [f"tensor {k!r} has shape {tuple(tensors[k].shape)} but the config expects "
                 f"{tuple(v.shape)}" for k, v in expected.items()
                 if k in tensors and tensors[k].shape != v.shape]
    if problems:
        more = f" (and {len(problems) - 5} more)" if len(problems) > 5 else ""
        raise CheckpointError(f"{path} does not match {cfg_path}: " + "; ".join(problems[:5])
                              + more)
    module.load_state_dict({k: v.to(expected[k].dtype) for k, v in tensors.items()})


def load_generator(directory: str | os.PathLike, map_location: str | torch.device = "cpu"
                   ) -> Generator:
    """Read a bundle written by `save_generator`; every model in eval mode on `map_location`."""
    directory = Path(directory)
    cfg_path = _need(directory / CONFIG_NAME, "the bundle's config")
    try:
        payload = json.loads(cfg_path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise CheckpointError(f"{cfg_path}: not a readable JSON file ({err})") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"{cfg_path}: expected a JSON object with \"format\": "
                              f"\"{FORMAT}\"")
    try:
        tcfg = TransformerConfig.from_dict(payload.get("transformer") or {})
        transformer = MaskedTransformer(tcfg)
        lraw = payload.get("length")
        length = LengthEstimator(LengthConfig.from_dict(lraw)) if lraw is not None else None
    except (ValueError, TypeError) as err:
        raise CheckpointError(f"{cfg_path}: {err}") from None
    _load_weights(_need(directory / MODEL_NAME, "transformer weights"), transformer, cfg_path)
    if length is not None:
        _load_weights(_need(directory / LENGTH_NAME, "length-estimator weights"), length,
                      cfg_path)
    tok_dir = _need(directory / TOKENIZER_DIR, "the tokenizer folder")
    tokenizer = MSQTokenizer.from_pretrained(tok_dir, map_location=map_location)
    if list(tokenizer.codebook_sizes) != list(transformer.codebook_sizes):
        raise CheckpointError(f"{tok_dir}: tokenizer codebook sizes {tokenizer.codebook_sizes} "
                              f"differ from {cfg_path}'s transformer codebook_sizes "
                              f"{transformer.codebook_sizes}")
    transformer.to(map_location).eval()
    if length is not None:
        length.to(map_location).eval()
    return Generator(transformer, tokenizer, length, payload.get("text_model"),
                     dict(payload.get("meta") or {}))
