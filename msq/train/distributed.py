"""DDP for the training loop (torchrun): the process's place in the run, agreeing across ranks,
and the end-of-run replica check. gloo on CPU, nccl on GPU; a single process needs none of it."""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import torch
from torch import nn

from msq_hsi.atomic import write_atomic


class Dist(NamedTuple):
    """This process's place in the run (torchrun's environment; a single process by default)."""

    rank: int = 0
    world: int = 1
    device: torch.device = torch.device("cpu")


def init_distributed() -> Dist:
    """(rank, world, device) from the torchrun environment; gloo on CPU, nccl on GPU."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    if world > 1:
        backend = "nccl" if torch.cuda.is_available() else "gloo"
        torch.distributed.init_process_group(backend)
    device = torch.device(f"cuda:{int(os.environ.get('LOCAL_RANK', 0))}"
                          if torch.cuda.is_available() else "cpu")
    return Dist(rank, world, device)


def any_rank(flags: Sequence[bool], world: int, device: torch.device) -> list[bool]:
    """Each flag True on every rank when it is True on any (so all ranks stop together)."""
    if world <= 1:
        return list(flags)
    t = torch.tensor([float(f) for f in flags], device=device)
    torch.distributed.all_reduce(t)
    return [bool(v > 0) for v in t.tolist()]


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


