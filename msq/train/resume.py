"""The exact-resume checkpoint folder of a training run (`out/ckpt`), no pickle anywhere.

    ckpt/model.safetensors      the trained module's state dict, every tensor in its own dtype
    ckpt/optimizer.safetensors  the optimizer's tensors, flattened to `state.<param>.<key>`
    ckpt/<trainer's files>      e.g. the tokenizer's ema.safetensors
    ckpt/state.json             step, data position, elapsed time, the optimizer's param groups,
                                the RNG states (base64) and the run's config

A save is atomic as a whole: the files go to a fresh `.ckpt.partial/` beside the folder, which
then replaces `ckpt/` by two renames (the old one is kept as `.ckpt.previous/` until the new
one is in place, and `recover` puts it back after a crash between the two). So a resume never
mixes files of two steps. Everything `load_checkpoint` refuses raises `CheckpointError` naming
the file: a truncated file, a model of another configuration (e.g. another representation),
an optimizer state that does not fit the model.
"""

from __future__ import annotations

import base64
import json
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
from safetensors.torch import save_file
from torch import nn

from msq.checkpoint import CheckpointError, read_tensors, read_weights, write_weights
from msq_hsi.atomic import atomic_path, write_atomic

STATE_NAME = "state.json"
MODEL_NAME = "model.safetensors"
OPTIMIZER_NAME = "optimizer.safetensors"


# ---- RNG states ----------------------------------------------------------------------------

def state_b64(state: torch.Tensor) -> str:
    """A torch RNG state (uint8 tensor) -> base64 text for JSON."""
    return base64.b64encode(state.cpu().numpy().tobytes()).decode()


def state_from_b64(text: str) -> torch.Tensor:
    return torch.from_numpy(np.frombuffer(base64.b64decode(text), dtype=np.uint8).copy())


def rng_states(device: torch.device) -> dict[str, str]:
    """The global RNG states a resumed run must restore: torch's CPU one, and the device's
    own on CUDA (dropout there draws from it)."""
    out = {"torch_rng": state_b64(torch.get_rng_state())}
    if device.type == "cuda":
        out["cuda_rng"] = state_b64(torch.cuda.get_rng_state(device))
    return out


def set_rng_states(state: dict[str, Any], device: torch.device) -> None:
    torch.set_rng_state(state_from_b64(state["torch_rng"]))
    if device.type == "cuda" and "cuda_rng" in state:
        torch.cuda.set_rng_state(state_from_b64(state["cuda_rng"]), device)


# ---- optimizer state -----------------------------------------------------------------------

def save_optimizer(path: Path, opt: torch.optim.Optimizer) -> list[dict]:
    """Write the optimizer tensors to `path` (safetensors); returns its param groups (JSON)."""
    sd = opt.state_dict()
    tensors = {f"state.{i}.{k}": v.detach().cpu().contiguous()
               for i, st in sd["state"].items() for k, v in st.items()}
    with atomic_path(path) as tmp:
        save_file(tensors, str(tmp))
    return sd["param_groups"]


def load_optimizer(path: Path, opt: torch.optim.Optimizer, param_groups: list[dict]) -> None:
    """Restore `opt` from `save_optimizer`'s file and groups, after checking that every state
    tensor belongs to a parameter of this optimizer and has its shape."""
    params = [p for g in opt.param_groups for p in g["params"]]
    flat = read_tensors(path, f"the optimizer state of {len(params)} parameters")
    per: dict[int, dict[str, torch.Tensor]] = {}
    for key, v in flat.items():
        parts = key.split(".", 2)
        if len(parts) != 3 or parts[0] != "state" or not parts[1].isdigit():
            raise CheckpointError(f"{path}: unexpected tensor {key!r}; expected "
                                  "'state.<parameter>.<key>' names")
        i = int(parts[1])
        if i >= len(params):
            raise CheckpointError(f"{path}: state for parameter {i}, but this run's optimizer "
                                  f"has {len(params)} parameters (another model configuration)")
        if v.ndim > 0 and v.shape != params[i].shape:
            raise CheckpointError(
                f"{path}: tensor {key!r} has shape {tuple(v.shape)} but parameter {i} of this "
                f"run's model has shape {tuple(params[i].shape)} (another model configuration)")
        per.setdefault(i, {})[parts[2]] = v
    try:
        opt.load_state_dict({"state": per, "param_groups": param_groups})
    except (ValueError, KeyError, TypeError) as err:
        raise CheckpointError(f"{path}: the optimizer state does not fit this run's optimizer "
                              f"({err})") from None


# ---- the folder ----------------------------------------------------------------------------

def _siblings(directory: Path) -> tuple[Path, Path]:
    return (directory.parent / f".{directory.name}.partial",
            directory.parent / f".{directory.name}.previous")


def replace_folder(directory: Path, write: Callable[[Path], None]) -> Path:
    """Call `write(tmp)` on a fresh folder beside `directory`, then put it in `directory`'s
    place (the old one removed only once the new one is there); returns `directory`."""
    partial, previous = _siblings(directory)
    shutil.rmtree(partial, ignore_errors=True)
    partial.mkdir(parents=True)
    write(partial)
    shutil.rmtree(previous, ignore_errors=True)
    if directory.exists():
        directory.rename(previous)
    partial.rename(directory)
    shutil.rmtree(previous, ignore_errors=True)
    return directory


def recover(directory: Path) -> None:
    """After a crash between `replace_folder`'s two renames, put the previous folder back."""
    partial, previous = _siblings(directory)
    if not directory.exists() and previous.is_dir():
        previous.rename(directory)
    shutil.rmtree(partial, ignore_errors=True)


def has_checkpoint(directory: Path) -> bool:
    recover(directory)
    return (directory / STATE_NAME).is_file()


def save_checkpoint(directory: Path, module: nn.Module, opt: torch.optim.Optimizer,
                    state: dict[str, Any], device: torch.device,
                    save_extra: Callable[[Path], dict[str, Any]] | None = None) -> None:
    """Write the folder (module doc) for the current step; `state` holds the step and what the
    loop records, `save_extra(folder)` writes the trainer's files and returns its JSON state."""
    rng = rng_states(device)  # first: nothing below may have drawn from the RNG yet

    def write(folder: Path) -> None:
        groups = save_optimizer(folder / OPTIMIZER_NAME, opt)
        extra = save_extra(folder) if save_extra is not None else {}
        write_weights(folder / MODEL_NAME, module, dtype=None)
        write_atomic(folder / STATE_NAME, json.dumps(
            {**state, "param_groups": groups, **rng, **extra}, indent=1) + "\n")

    replace_folder(directory, write)


def load_checkpoint(directory: Path, module: nn.Module, opt: torch.optim.Optimizer,
                    device: torch.device,
                    load_extra: Callable[[Path, dict[str, Any]], None] | None = None
                    ) -> dict[str, Any]:
    """Restore module, optimizer, RNG and the trainer's extras from the folder; returns its
    state.json. CheckpointError names the file that is unreadable or does not fit."""
    path = directory / STATE_NAME
    try:
        state = json.loads(path.read_text())
        if not isinstance(state, dict) or not isinstance(state.get("step"), int):
            raise ValueError("expected a JSON object with an integer 'step'")
        groups, rng = state["param_groups"], state["torch_rng"]
        if not isinstance(groups, list) or not isinstance(rng, str):
            raise ValueError("'param_groups' must be a list and 'torch_rng' a string")
    except (OSError, UnicodeDecodeError, ValueError, KeyError) as err:
        raise CheckpointError(f"{path}: not a training state ({err})") from None
    read_weights(directory / MODEL_NAME, module, "this run's model configuration")
    load_optimizer(directory / OPTIMIZER_NAME, opt, groups)
    if load_extra is not None:
        load_extra(directory, state)
    try:
        set_rng_states(state, device)
    except (RuntimeError, ValueError) as err:
        raise CheckpointError(f"{path}: unusable RNG state ({err})") from None
    return state
