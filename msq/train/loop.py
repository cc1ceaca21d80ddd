"""Pieces every trainer shares (tokenizer and transformer): the lr schedule, exact-resume
checkpoint files (no pickle), the DDP set-up and replica check, and the curves PNG.

Optimizer state is stored as plain tensors in `optimizer.safetensors` (`state.<param>.<key>`) and
its param groups in the trainer's `state.json`; RNG states are base64 strings in that JSON.
"""

from __future__ import annotations

import base64
import json
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Protocol

import numpy as np
import torch
from safetensors.torch import load_file, save_file
from torch import nn

from msq_hsi.atomic import atomic_path, write_atomic


class Schedule(Protocol):
    lr: float
    min_lr: float
    warmup: int
    steps: int


def lr_at(cfg: Schedule, step: int) -> float:
    """Linear warm-up to `lr`, then cosine down to `min_lr` at `steps`."""
    if step < cfg.warmup:
        return cfg.lr * (step + 1) / cfg.warmup
    frac = min(1.0, (step - cfg.warmup) / max(1, cfg.steps - cfg.warmup))
    return cfg.min_lr + 0.5 * (cfg.lr - cfg.min_lr) * (1.0 + math.cos(math.pi * frac))


# ---- RNG and optimizer state ---------------------------------------------------------------

def state_b64(state: torch.Tensor) -> str:
    """A torch RNG state (uint8 tensor) -> base64 text for JSON."""
    return base64.b64encode(state.cpu().numpy().tobytes()).decode()


def state_from_b64(text: str) -> torch.Tensor:
    return torch.from_numpy(np.frombuffer(base64.b64decode(text), dtype=np.uint8).copy())


def rng_b64() -> str:
    return state_b64(torch.get_rng_state())


def save_optimizer(path: Path, opt: torch.optim.Optimizer) -> list[dict]:
    """Write the optimizer tensors to `path` (safetensors); returns its param groups (JSON)."""
    sd = opt.state_dict()
    tensors = {f"state.{i}.{k}": v.detach().cpu().contiguous()
               for i, st in sd["state"].items() for k, v in st.items()}
    with atomic_path(path) as tmp:
        save_file(tensors, str(tmp))
    return sd["param_groups"]


def load_optimizer(path: Path, opt: torch.optim.Optimizer, param_groups: list[dict]) -> None:
    flat = load_file(str(path))
    per: dict[int, dict[str, torch.Tensor]] = {}
    for key, v in flat.items():
        _, i, k = key.split(".", 2)
        per.setdefault(int(i), {})[k] = v
    opt.load_state_dict({"state": per, "param_groups": param_groups})


def write_state(directory: Path, state: dict) -> None:
    """state.json, written last: its step says the other files are complete for that step."""
    write_atomic(directory / "state.json", json.dumps(state, indent=1) + "\n")


# ---- distributed ---------------------------------------------------------------------------

def init_distributed() -> tuple[int, int, torch.device]:
    """(rank, world, device) from the torchrun environment; gloo on CPU, nccl on GPU."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    if world > 1:
        backend = "nccl" if torch.cuda.is_available() else "gloo"
        torch.distributed.init_process_group(backend)
    device = torch.device(f"cuda:{int(os.environ.get('LOCAL_RANK', 0))}"
                          if torch.cuda.is_available() else "cpu")
    return rank, world, device


def any_rank(flag: bool, world: int, device: torch.device) -> bool:
    """True on every rank when `flag` is True on any (so all ranks stop at the same step)."""
    if world <= 1:
        return flag
    t = torch.tensor([float(flag)], device=device)
    torch.distributed.all_reduce(t)
    return bool(t.item() > 0)


def finish_distributed(model: nn.Module, world: int, lead: bool, out: Path) -> None:
    """Gather every rank's weight checksum into out/replicas.json (the replicas must agree bit for
    bit), then shut the process group down."""
    if world <= 1:
        return
    flat = torch.cat([p.detach().reshape(-1).double() for p in model.parameters()])
    probe = torch.stack([flat.sum(), (flat * torch.arange(len(flat), dtype=flat.dtype,
                                                           device=flat.device)).sum()])
    gathered = [torch.zeros_like(probe) for _ in range(world)]
    torch.distributed.all_gather(gathered, probe)
    if lead:
        write_atomic(out / "replicas.json", json.dumps([g.tolist() for g in gathered]) + "\n")
    torch.distributed.barrier()
    torch.distributed.destroy_process_group()


# ---- curves --------------------------------------------------------------------------------

def plot_curves(csv_path: Path, png_path: Path, losses: Sequence[str],
                ylabel: str = "loss", log: bool = True) -> None:
    """Left: the `losses` columns of the metrics CSV over steps (val_* as markers); right: lr."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [line.split(",") for line in csv_path.read_text().splitlines()]
    head, rows = rows[0], rows[1:]
    col = {h: i for i, h in enumerate(head)}
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.5))
    for name in losses:
        pts = [(int(r[col["step"]]), float(r[col[name]])) for r in rows if r[col[name]]]
        if pts:
            ax[0].plot(*zip(*pts, strict=True), label=name, marker="o" if "val" in name else "")
    ax[0].set(xlabel="step", ylabel=ylabel, yscale="log" if log else "linear")
    ax[0].legend()
    pts = [(int(r[col["step"]]), float(r[col["lr"]])) for r in rows]
    ax[1].plot(*zip(*pts, strict=True))
    ax[1].set(xlabel="step", ylabel="lr")
    fig.tight_layout()
    with atomic_path(png_path) as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    plt.close(fig)
