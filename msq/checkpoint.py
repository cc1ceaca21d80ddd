"""Model folders: `config.json` plus float32 safetensors weights, and no pickle anywhere.

One folder holds one model of one *format* (`FolderFormat`: the tokenizer's "msq-tokenizer",
the generator bundle's "msq-generator", the evaluator's "msq-eval", and whatever later stages
define):

    DIR/config.json           {"format": NAME, "format_version": 1, ...the user's payload}
    DIR/<name>.safetensors    the state dict of each module, float32, contiguous

    save_pretrained(dir, FMT, payload, {"model": net})          # weights first, config last
    payload = read_config(dir, FMT, known_keys={"config", ...})  # checked JSON object
    load_weights(dir, "model", net)                              # shapes, names, finite values

Every file is written atomically (`msq_hsi.atomic`), the weights before config.json, and an old
config.json is removed before new weights replace the old ones: a folder never has a config for
weights not yet written, even when a save over an existing folder is cut short.

Everything a reader refuses raises `CheckpointError` (a `ValueError`) naming the file and what
was expected; a missing file raises `MissingCheckpointFile` (also a `FileNotFoundError`).
Weights are refused when a tensor is missing, unexpected, of another shape, unreadable
(truncated, not safetensors) or not finite: damaged bytes (a block overwritten by 0xFF reads as
NaN) would otherwise load and make the model produce garbage.

Extra modules (a generator bundle's scene encoder, defined outside msq) are rebuilt by *kind*:
`register_module_kind("affordance.scene_encoder", factory)` where `factory(config) -> nn.Module`,
and the module exposes `module_kind` and `config_dict()` (`ConfigurableModule`) so it can be
saved. Kinds are named "<package>.<name>": importing <package> registers them.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import torch
from safetensors import safe_open
from safetensors.torch import save as save_safetensors
from torch import nn

from msq_hsi.atomic import atomic_path, write_atomic

CONFIG_NAME = "config.json"
WEIGHTS_SUFFIX = ".safetensors"
_MAX_LISTED = 5  # problems quoted in one message; the rest are counted


class CheckpointError(ValueError):
    """A model folder whose files are unreadable or disagree with each other."""


class MissingCheckpointFile(CheckpointError, FileNotFoundError):
    """A file a model folder needs is not there."""


@dataclass(frozen=True)
class FolderFormat:
    """The kind of a model folder, as config.json's "format" names it.

    `title` says what such a folder is ("generator bundle") and `layout` which files it holds,
    for messages; `version` is the newest "format_version" this code writes and reads."""

    name: str
    title: str
    layout: str
    version: int = 1


# ---- files -------------------------------------------------------------------------------------


def weights_path(directory: str | os.PathLike, name: str) -> Path:
    """`DIR/<name>.safetensors`."""
    return Path(directory) / f"{name}{WEIGHTS_SUFFIX}"


def require_file(path: Path, what: str, fmt: FolderFormat) -> Path:
    """`path` when it exists, else `MissingCheckpointFile` saying what it is and the layout."""
    if not path.exists():
        raise MissingCheckpointFile(f"{fmt.title} file not found: {path} ({what}); "
                                    f"{fmt.layout}")
    return path


def write_weights(path: str | os.PathLike, module: nn.Module,
                  dtype: torch.dtype | None = torch.float32) -> None:
    """Write `module.state_dict()` to `path` atomically: contiguous CPU tensors, converted to
    `dtype` (None keeps each tensor's own dtype, e.g. for a training checkpoint)."""
    tensors = {k: v.detach().to("cpu", dtype).contiguous() if dtype is not None
               else v.detach().cpu().contiguous() for k, v in module.state_dict().items()}
    with atomic_path(path) as tmp:
        tmp.write_bytes(save_safetensors(tensors, metadata={"format": "pt"}))


def read_tensors(path: Path, expects: str) -> dict[str, torch.Tensor]:
    """Every tensor of a safetensors file (CPU); `expects` says what should be there, for the
    message when the file is unreadable or truncated."""
    try:
        with safe_open(str(path), framework="pt", device="cpu") as fh:
            return {k: fh.get_tensor(k) for k in fh.keys()}  # noqa: SIM118 (not a dict)
    except Exception as err:  # SafetensorError, OSError, ...: a truncated or foreign file
        raise CheckpointError(f"{path}: unreadable or truncated safetensors file ({err}); "
                              f"{expects}") from None


def _summary(problems: list[str]) -> str:
    more = f" (and {len(problems) - _MAX_LISTED} more)" if len(problems) > _MAX_LISTED else ""
    return "; ".join(problems[:_MAX_LISTED]) + more


def read_weights(path: str | os.PathLike, module: nn.Module, config_path: str | os.PathLike,
                 describe: str = "") -> None:
    """Load `path` into `module` (in place, cast to its dtypes) after checking it: the same
    tensor names and shapes as `module` (built from `config_path`, summarised by `describe`,
    e.g. "(width=64, depth=2)") and finite values. CheckpointError names what is wrong."""
    path = Path(path)
    expected = module.state_dict()
    nbytes = sum(v.numel() * 4 for v in expected.values())
    tensors = read_tensors(path, f"{config_path} expects {len(expected)} float32 tensors, "
                                 f"{nbytes} bytes of weights")
    where = f" {describe}" if describe else ""
    problems = [f"tensor {k!r} is missing" for k in sorted(set(expected) - set(tensors))]
    problems += [f"unexpected tensor {k!r}" for k in sorted(set(tensors) - set(expected))]
    problems += [f"tensor {k!r} has shape {tuple(tensors[k].shape)} but the config expects "
                 f"{tuple(v.shape)}" for k, v in expected.items()
                 if k in tensors and tensors[k].shape != v.shape]
    if problems:
        raise CheckpointError(f"{path} does not match {config_path}{where}: "
                              + _summary(problems))
    bad = []
    for k, v in tensors.items():
        if v.is_floating_point() and not torch.isfinite(v).all():
            n = int((~torch.isfinite(v)).sum())
            bad.append(f"tensor {k!r} holds {n} NaN/inf of {v.numel()} values")
    if bad:
        raise CheckpointError(f"{path}: damaged weights, " + _summary(bad) + "; a model "
                              "folder must hold finite weights (re-copy or re-export it)")
    module.load_state_dict({k: v.to(expected[k].dtype) for k, v in tensors.items()})


# ---- config.json -------------------------------------------------------------------------------


def write_config(directory: str | os.PathLike, fmt: FolderFormat, payload: Mapping[str, Any]
                 ) -> Path:
    """Write `DIR/config.json` atomically: "format" and "format_version" first, then `payload`
    (JSON-serialisable); returns its path."""
    body = {"format": fmt.name, "format_version": fmt.version, **payload}
    return write_atomic(Path(directory) / CONFIG_NAME, json.dumps(body, indent=2) + "\n")


def read_config(directory: str | os.PathLike, fmt: FolderFormat,
                known_keys: Collection[str] | None = None) -> dict[str, Any]:
    """The checked JSON object of `DIR/config.json`: of format `fmt` (a folder of another
    format is refused naming both), a format_version this code reads (absent = 1), and, when
    `known_keys` is given, no top-level key outside it (besides format/format_version)."""
    path = require_file(Path(directory) / CONFIG_NAME, f"the {fmt.title}'s config", fmt)
    try:
        payload = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise CheckpointError(f"{path}: not a readable JSON file ({err})") from None
    want = f"expected a JSON object with \"format\": \"{fmt.name}\" (the {fmt.title} format)"
    if not isinstance(payload, dict):
        raise CheckpointError(f"{path}: {want}, got a JSON {type(payload).__name__}")
    found = payload.get("format")
    if found != fmt.name:
        what = (f"this folder is \"{found}\"" if isinstance(found, str)
                else "it has no \"format\" key")
        raise CheckpointError(f"{path}: {want}; {what}")
    version = payload.get("format_version", 1)
    if not isinstance(version, int) or isinstance(version, bool) or not 1 <= version <= \
            fmt.version:
        raise CheckpointError(f"{path}: format_version {version!r}; this code reads "
                              f"{fmt.name} format_version 1 to {fmt.version}")
    if known_keys is not None:
        unknown = sorted(set(payload) - set(known_keys) - {"format", "format_version"})
        if unknown:
            raise CheckpointError(f"{path}: unknown keys {unknown}; a {fmt.name} config.json "
                                  f"holds {sorted(known_keys)}")
    return payload


def read_section(payload: Mapping[str, Any], key: str, fields: Collection[str],
                 config_path: str | os.PathLike) -> dict[str, Any]:
    """`payload[key]` checked to be a JSON object whose keys are among `fields` (a dataclass's
    field names), for `TheConfig(**section)`."""
    raw = payload.get(key)
    if not isinstance(raw, dict):
        raise CheckpointError(f"{config_path}: {key!r} must be a JSON object with keys from "
                              f"{sorted(fields)}, got {type(raw).__name__}")
    unknown = sorted(set(raw) - set(fields))
    if unknown:
        raise CheckpointError(f"{config_path}: {key!r} has unknown keys {unknown}; expected a "
                              f"subset of {sorted(fields)}")
    return raw


# ---- whole folders -----------------------------------------------------------------------------


def save_pretrained(directory: str | os.PathLike, fmt: FolderFormat, payload: Mapping[str, Any],
                    modules: Mapping[str, nn.Module | None]) -> Path:
    """Write each module to `DIR/<name>.safetensors` (a None module removes a stale file of that
    name), then config.json; returns the folder. An existing config.json goes first, so a save
    cut short leaves a folder without config, never one whose config describes other weights."""
    directory = Path(directory)
    (directory / CONFIG_NAME).unlink(missing_ok=True)
    for name, module in modules.items():
        if module is None:
            weights_path(directory, name).unlink(missing_ok=True)
        else:
            write_weights(weights_path(directory, name), module)
    write_config(directory, fmt, payload)
    return directory


def load_weights(directory: str | os.PathLike, name: str, module: nn.Module, fmt: FolderFormat,
                 what: str = "weights", describe: str = "") -> nn.Module:
    """`read_weights` of `DIR/<name>.safetensors` into `module` (MissingCheckpointFile when the
    file is absent); returns the module."""
    directory = Path(directory)
    path = require_file(weights_path(directory, name), what, fmt)
    read_weights(path, module, directory / CONFIG_NAME, describe)
    return module


def build(config_path: str | os.PathLike, factory: Callable[..., Any], *args: Any,
          **kwargs: Any) -> Any:
    """`factory(*args, **kwargs)` (a model built from a config), any ValueError / TypeError
    it raises turned into a CheckpointError naming `config_path`."""
    try:
        return factory(*args, **kwargs)
    except (ValueError, TypeError) as err:
        raise CheckpointError(f"{config_path}: {err}") from None


# ---- module kinds (extra modules rebuilt from config.json) ------------------------------------


@runtime_checkable
class ConfigurableModule(Protocol):
    """What an extra module saved by kind exposes: its registered kind and a JSON config that
    the kind's factory turns back into an equal (untrained) module."""

    module_kind: str

    def config_dict(self) -> dict[str, Any]: ...


ModuleFactory = Callable[[dict[str, Any]], nn.Module]
_KINDS: dict[str, ModuleFactory] = {}
_KIND_NAME = re.compile(r"^[a-z_][a-z0-9_]*(\.[a-z_][a-z0-9_]*)+$")


def register_module_kind(kind: str, factory: ModuleFactory) -> None:
    """Make `kind` ("<package>.<name>", e.g. "affordance.scene_encoder") rebuildable:
    `factory(config)` returns the module whose `config_dict()` gave `config`. Registering the
    same factory again is a no-op; another factory under a taken kind is refused."""
    if not _KIND_NAME.match(kind):
        raise ValueError(f"module kind {kind!r}: expected '<package>.<name>' in lower case, "
                         "e.g. 'affordance.scene_encoder'")
    if kind in _KINDS and _KINDS[kind] is not factory:
        raise ValueError(f"module kind {kind!r} is already registered (by "
                         f"{getattr(_KINDS[kind], '__module__', '?')})")
    _KINDS[kind] = factory


def module_kinds() -> list[str]:
    """The registered kinds, sorted."""
    return sorted(_KINDS)


def build_module(kind: str, config: dict[str, Any], where: str) -> nn.Module:
    """The untrained module of a registered `kind` built from `config`; `where` names the
    config.json entry for messages. An unknown kind lists the registered ones and says which
    package registers kinds of that name."""
    if kind not in _KINDS:
        package = kind.split(".", 1)[0]
        raise CheckpointError(f"{where}: unknown module kind {kind!r}; registered kinds: "
                              f"{module_kinds() or 'none'}. Kinds named '{package}.*' are "
                              f"registered by the {package!r} package: import {package} "
                              "before loading")
    module = build(where, _KINDS[kind], dict(config))
    if not isinstance(module, nn.Module):
        raise CheckpointError(f"{where}: the factory of kind {kind!r} returned "
                              f"{type(module).__name__}, not an nn.Module")
    return module


def module_entry(name: str, module: nn.Module) -> dict[str, Any]:
    """`{"kind": ..., "config": ...}` of an extra module for config.json; ValueError when the
    module cannot be rebuilt from it (no `module_kind` / `config_dict`, or an unregistered
    kind)."""
    if not isinstance(module, ConfigurableModule):
        raise ValueError(f"extra module {name!r} ({type(module).__name__}) needs a "
                         "`module_kind` attribute and a `config_dict()` method to be saved")
    if module.module_kind not in _KINDS:
        raise ValueError(f"extra module {name!r}: kind {module.module_kind!r} is not "
                         f"registered (msq.checkpoint.register_module_kind); registered: "
                         f"{module_kinds() or 'none'}")
    config = module.config_dict()
    try:
        json.dumps(config)
    except (TypeError, ValueError) as err:
        raise ValueError(f"extra module {name!r}: config_dict() is not JSON ({err})") from None
    return {"kind": module.module_kind, "config": config}
