"""The generator bundle: everything `msq generate` / `msq edit` need, in one folder (no pickle).

    DIR/config.json           {"format": "msq-generator", "transformer": {...}, "length": {...} |
                               null, "text_model": str | null, "meta": {...},
                               "extras": {NAME: {"kind": KIND, "config": {...}}}}
    DIR/model.safetensors     the MaskedTransformer's float32 weights
    DIR/length.safetensors    the LengthEstimator's weights (when there is one)
    DIR/<NAME>.safetensors    each extra module's weights (e.g. a scene encoder)
    DIR/tokenizer/            the tokenizer (MSQTokenizer.save_pretrained)

Extra modules are defined outside msq (the affordance / scene encoder of stage 2): each exposes
`module_kind` and `config_dict()`, and its package registers a factory for its kind with
`msq.checkpoint.register_module_kind`, so `load_generator` rebuilds it from config.json.
"extras" is absent from bundles without extra modules.

Files are written by msq.checkpoint: each atomically, the weights before config.json.
`load_generator` checks each file and raises CheckpointError (or MissingCheckpointFile) naming
the file and what it expected.
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import torch
from torch import nn

from msq.checkpoint import (
    CONFIG_NAME,
    CheckpointError,
    FolderFormat,
    build,
    build_module,
    load_weights,
    module_entry,
    read_config,
    require_file,
    save_pretrained,
)
from msq.length import LengthConfig, LengthEstimator
from msq.tokenizer import MSQTokenizer
from msq.transformer import MaskedTransformer, TransformerConfig
from msq_hsi.paths import checkpoint_path

TOKENIZER_DIR = "tokenizer"
GENERATOR_FORMAT = FolderFormat(
    "msq-generator", "generator checkpoint",
    f"a bundle holds {CONFIG_NAME}, model.safetensors, {TOKENIZER_DIR}/ and, with a length "
    "estimator, length.safetensors")
_KEYS = {"transformer", "length", "text_model", "meta", "num_parameters", "extras"}
_RESERVED = {"model", "length", "config", TOKENIZER_DIR}  # names an extra may not take
_EXTRA_NAME = re.compile(r"^[a-z][a-z0-9_]*$")


@dataclass
class Generator:
    transformer: MaskedTransformer
    tokenizer: MSQTokenizer
    length: LengthEstimator | None = None
    text_model: str | None = None   # local text-encoder folder; None = msq.text default (MiniLM)
    meta: dict = field(default_factory=dict)   # task ("t2m" | "edit"), fps, max_frames, summary
    extras: dict[str, nn.Module] = field(default_factory=dict)  # e.g. {"scene": encoder}


def _check_extra_name(name: object, where: str) -> str:
    if not isinstance(name, str) or not _EXTRA_NAME.match(name) or name in _RESERVED:
        raise ValueError(f"{where}: extra module name {name!r} must be lower-case letters, "
                         f"digits and _ (it names NAME.safetensors) and not one of "
                         f"{sorted(_RESERVED)}")
    return name


def _old_extras(directory: Path) -> set[str]:
    """Extra names an existing bundle's config.json lists (their weights may go stale)."""
    try:
        old = json.loads((directory / CONFIG_NAME).read_text()).get("extras") or {}
    except (OSError, ValueError, AttributeError):
        return set()
    return {n for n in old if isinstance(n, str) and _EXTRA_NAME.match(n) and n not in _RESERVED}


def save_generator(directory: str | os.PathLike, gen: Generator) -> Path:
    """Write the bundle into `directory` (created); returns it."""
    directory = Path(directory)
    if list(gen.tokenizer.codebook_sizes) != list(gen.transformer.codebook_sizes):
        raise ValueError(f"tokenizer codebook sizes {gen.tokenizer.codebook_sizes} differ from "
                         f"the transformer's {gen.transformer.codebook_sizes}")
    extras = {_check_extra_name(n, "save_generator"): module_entry(n, m)
              for n, m in gen.extras.items()}
    stale = _old_extras(directory) - set(extras)
    (directory / CONFIG_NAME).unlink(missing_ok=True)  # no config over half-written weights
    gen.tokenizer.save_pretrained(directory / TOKENIZER_DIR)
    payload = {"transformer": gen.transformer.config.to_dict(),
               "length": gen.length.config.to_dict() if gen.length is not None else None,
               "text_model": gen.text_model, "meta": gen.meta,
               "num_parameters": gen.transformer.num_parameters()}
    if extras:
        payload["extras"] = extras
    modules = {"model": gen.transformer, "length": gen.length, **gen.extras,
               **{n: None for n in stale}}
    return save_pretrained(directory, GENERATOR_FORMAT, payload, modules)


def _load_extras(directory: Path, raw: object, map_location: str | torch.device
                 ) -> dict[str, nn.Module]:
    cfg_path = directory / CONFIG_NAME
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        raise CheckpointError(f"{cfg_path}: 'extras' must be a JSON object "
                              "{NAME: {\"kind\": ..., \"config\": {...}}}")
    out: dict[str, nn.Module] = {}
    for name, entry in raw.items():
        where = f"{cfg_path} extras[{name!r}]"
        try:
            _check_extra_name(name, where)
        except ValueError as err:
            raise CheckpointError(str(err)) from None
        if (not isinstance(entry, dict) or not isinstance(entry.get("kind"), str)
                or not isinstance(entry.get("config"), dict)):
            raise CheckpointError(f"{where}: expected {{\"kind\": str, \"config\": {{...}}}}")
        module = build_module(entry["kind"], entry["config"], where)
        load_weights(directory, name, module, GENERATOR_FORMAT,
                     f"weights of the extra module {name!r}", describe=f"extras[{name!r}]")
        out[name] = module.to(map_location).eval()
    return out


def load_generator(directory: str | os.PathLike, map_location: str | torch.device = "cpu"
                   ) -> Generator:
    """Read a bundle written by `save_generator`; every model in eval mode on `map_location`.
    Extra modules need their kind registered first (import the package that defines them)."""
    directory = checkpoint_path(directory)
    payload = read_config(directory, GENERATOR_FORMAT, known_keys=_KEYS)
    cfg_path = directory / CONFIG_NAME
    tcfg = build(cfg_path, TransformerConfig.from_dict, payload.get("transformer") or {})
    transformer = build(cfg_path, MaskedTransformer, tcfg)
    lraw = payload.get("length")
    length = (build(cfg_path, lambda: LengthEstimator(LengthConfig.from_dict(lraw)))
              if lraw is not None else None)
    load_weights(directory, "model", transformer, GENERATOR_FORMAT, "transformer weights")
    if length is not None:
        load_weights(directory, "length", length, GENERATOR_FORMAT, "length-estimator weights")
    tok_dir = require_file(directory / TOKENIZER_DIR, "the tokenizer folder", GENERATOR_FORMAT)
    tokenizer = MSQTokenizer.from_pretrained(tok_dir, map_location=map_location)
    if list(tokenizer.codebook_sizes) != list(transformer.codebook_sizes):
        raise CheckpointError(f"{tok_dir}: tokenizer codebook sizes {tokenizer.codebook_sizes} "
                              f"differ from {cfg_path}'s transformer codebook_sizes "
                              f"{transformer.codebook_sizes}")
    extras = _load_extras(directory, payload.get("extras"), map_location)
    transformer.to(map_location).eval()
    if length is not None:
        length.to(map_location).eval()
    return Generator(transformer, tokenizer, length, payload.get("text_model"),
                     dict(payload.get("meta") or {}), extras)
