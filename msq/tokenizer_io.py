"""Tokenizer checkpoints: a folder with `config.json` (the resolved TokenizerConfig and the
whole scale preset) and `model.safetensors` (float32 weights); no pickle anywhere."""

from __future__ import annotations

import json
import os
from dataclasses import asdict, fields
from pathlib import Path

import torch
from safetensors import safe_open
from safetensors.torch import save as save_safetensors

from msq.representation import available_representations
from msq.scales import ScaleConfigError, ScalePreset, get_scale_preset
from msq.tokenizer import MSQTokenizer, TokenizerConfig
from msq_hsi.atomic import atomic_path, write_atomic

CONFIG_NAME = "config.json"
WEIGHTS_NAME = "model.safetensors"
FORMAT = "msq-tokenizer"


class CheckpointError(ValueError):
    """A tokenizer checkpoint folder whose files are unreadable or disagree with each other."""


def save_tokenizer(model: MSQTokenizer, directory: str | os.PathLike) -> Path:
    """Weights first, then the config, so a folder never has a config for weights not written."""
    directory = Path(directory)
    tensors = {k: v.detach().to("cpu", torch.float32).contiguous()
               for k, v in model.state_dict().items()}
    with atomic_path(directory / WEIGHTS_NAME) as tmp:
        tmp.write_bytes(save_safetensors(tensors, metadata={"format": "pt"}))
    payload = {"format": FORMAT, "format_version": 1, "config": asdict(model.config),
               "scale_preset": model.preset.to_dict(), "feature_dim": model.dim,
               "num_parameters": model.num_parameters()}
    write_atomic(directory / CONFIG_NAME, json.dumps(payload, indent=2) + "\n")
    return directory


def _read_config(path: Path) -> tuple[TokenizerConfig, ScalePreset]:
    try:
        payload = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise CheckpointError(f"{path}: not a readable JSON file ({err})") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"{path}: expected a JSON object with \"format\": \"{FORMAT}\"")
    raw = payload.get("config")
    known = {f.name for f in fields(TokenizerConfig)}
    if not isinstance(raw, dict) or set(raw) - known:
        extra = sorted(set(raw) - known) if isinstance(raw, dict) else raw
        raise CheckpointError(f"{path}: 'config' has unknown keys {extra}; expected a subset "
                              f"of {sorted(known)}")
    config = TokenizerConfig(**raw)
    try:
        if "scale_preset" in payload:
            preset = ScalePreset.from_dict(payload["scale_preset"])
        else:
            preset = get_scale_preset(str(config.scales))
    except ScaleConfigError as err:
        raise CheckpointError(f"{path}: {err}") from None
    if str(config.scales) != preset.name:
        raise CheckpointError(f"{path}: config says scales={config.scales!r} but its "
                              f"scale_preset is named {preset.name!r}; expected the same name")
    if config.representation not in available_representations():
        raise CheckpointError(f"{path}: unknown representation {config.representation!r}; "
                              f"expected one of {available_representations()}")
    return config, preset


def load_tokenizer(directory: str | os.PathLike, map_location: str | torch.device = "cpu"
                   ) -> MSQTokenizer:
    """`MSQTokenizer.from_pretrained`, as a function."""
    directory = Path(directory)
    cfg_path, w_path = directory / CONFIG_NAME, directory / WEIGHTS_NAME
    for path in (cfg_path, w_path):
        if not path.is_file():
            raise FileNotFoundError(f"tokenizer checkpoint file not found: {path} (a checkpoint "
                                    f"folder holds {CONFIG_NAME} and {WEIGHTS_NAME})")
    config, preset = _read_config(cfg_path)
    try:
        model = MSQTokenizer(config, preset=preset)
    except (ValueError, TypeError) as err:
        raise CheckpointError(f"{cfg_path}: {err}") from None
    expected = model.state_dict()
    try:
        with safe_open(str(w_path), framework="pt", device="cpu") as fh:
            tensors = {k: fh.get_tensor(k) for k in fh.keys()}  # noqa: SIM118 (not a dict)
    except Exception as err:  # safetensors raises its own SafetensorError, OSError, ...
        nbytes = sum(v.numel() * 4 for v in expected.values())
        raise CheckpointError(
            f"{w_path}: unreadable or truncated safetensors file ({err}); {cfg_path} expects "
            f"{len(expected)} float32 tensors, {nbytes} bytes of weights") from None
    problems = [f"tensor {k!r} is missing" for k in sorted(set(expected) - set(tensors))]
    problems += [f"unexpected tensor {k!r}" for k in sorted(set(tensors) - set(expected))]
    problems += [f"tensor {k!r} has shape {tuple(tensors[k].shape)} but the config expects "
                 f"{tuple(v.shape)}" for k, v in expected.items()
                 if k in tensors and tensors[k].shape != v.shape]
    if problems:
        c = config
        more = f" (and {len(problems) - 5} more)" if len(problems) > 5 else ""
        raise CheckpointError(
            f"{w_path} does not match {cfg_path} (representation={c.representation}, "
            f"scales={c.scales}, width={c.width}, depth={c.depth}, latent_dim={c.latent_dim}): "
            + "; ".join(problems[:5]) + more)
    model.load_state_dict({k: v.to(expected[k].dtype) for k, v in tensors.items()})
    model.source = str(cfg_path)
    return model.to(map_location).eval()

