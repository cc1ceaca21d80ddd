"""Train the MSQ tokenizer: `msq train-tokenizer data=DIR out=DIR steps=N [representation=...]`.

nanoGPT-style, top to bottom: config -> data (windows, normalisation from the training set) ->
model (+ DDP under torchrun) -> AdamW, warm-up + cosine lr -> loop (Eq. 1 loss as the module
computes it, clipping, optional EMA, CSV log, periodic exact-resume checkpoints) -> final model.

Checkpoint `out/ckpt/` (no pickle anywhere): `model.safetensors` + `config.json` (the loadable
tokenizer), `optimizer.safetensors` (AdamW tensors flattened to `state.<param>.<key>`),
`ema.safetensors` (when EMA is on), `state.json` (step, data position, lr, param groups, RNG
state). `out/final/` holds the model to ship (the EMA weights when EMA is on). Resume is exact:
the lr is a pure function of the step and the data order of (seed, epoch), so N straight steps
and N/2 + resume + N/2 give bit-identical weights on CPU.

Runs under `torchrun --nproc_per_node=N -m msq.train.train_tokenizer key=value ...` too: gloo on
CPU, nccl on GPU, each rank a DistributedSampler share; rank 0 alone writes files.
"""

from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import torch
from safetensors.torch import load_file, save_file
from torch import nn

from msq.config import compose
from msq.tokenizer import MSQTokenizer, TokenizerConfig
from msq.train import data as D
from msq.train import loop as C
from msq.train.loop import lr_at  # noqa: F401 (re-exported: tests and callers use it)
from msq_hsi.atomic import atomic_path
from msq_hsi.paths import data_root


@dataclass
class TrainConfig:
    """configs/train/tokenizer.yaml."""

    data: str | None = "outputs/corpus/train"      # synthetic Motion NPZ folder (or features NPZ)
    heldout: str | None = "outputs/corpus/heldout"  # held-out synthetic folder (disjoint seeds)
    data_limit: int | None = None                   # first N files of `data` only (tests)
    cmu: str | None = "default"                     # CMU BVH folder; "default" = data_root()/cmu
    cmu_train: list[str] = field(default_factory=lambda: ["01_01", "131_01", "140_09", "74_12"])
    cmu_heldout: list[str] = field(default_factory=lambda: ["131_02", "19_14"])
    humanml3d: str | None = None                    # HumanML3D folder (train split) when present
    representation: str | None = None               # shortcut for tokenizer.representation
    out: str = "outputs/train_tokenizer"
    steps: int = 2000
    batch_size: int = 32                            # per process
    window: int = 64                                # frames per training window
    stride: int = 32
    lr: float = 1e-4                                # max lr (the default)
    min_lr: float = 1e-5
    warmup: int = 100
    weight_decay: float = 0.0
    betas: list[float] = field(default_factory=lambda: [0.9, 0.99])
    grad_clip: float = 1.0
    ema: float = 0.0                                # EMA decay; 0 = off
    std_floor: float = 0.01                         # floor of the normalisation std
    seed: int = 0
    threads: int = 0                                # torch threads per process; 0 = leave
    log_every: int = 10
    eval_every: int = 200                           # held-out loss; 0 = never
    save_every: int = 200
    max_minutes: float = 0.0                        # wall budget: stop (and save) after; 0 = none
    stop_at: int = 0                                # stop (and save) after this step; 0 = steps
    resume: bool = True                             # continue from out/ckpt when present
    progress: bool = True
    tokenizer: TokenizerConfig = field(default_factory=TokenizerConfig)


class _LossOnly(nn.Module):
    """What DDP wraps: forward returns plain tensors, so gradient hooks see all outputs."""

    def __init__(self, model: MSQTokenizer) -> None:
        super().__init__()
        self.model = model

    def forward(self, feats: torch.Tensor, lengths: torch.Tensor) -> tuple[torch.Tensor, ...]:
        out = self.model(feats, lengths)
        return out.loss, out.losses["recon"].detach(), out.losses["commit"].detach()


# ---- data ----------------------------------------------------------------------------------

def cmu_dir(cfg: TrainConfig) -> Path:
    return data_root() / "cmu" if cfg.cmu == "default" else Path(str(cfg.cmu))


def build_data(cfg: TrainConfig, model: MSQTokenizer) -> tuple[D.MotionWindows,
                                                             D.MotionWindows | None]:
    rep, fps, dim = model.config.representation, model.fps, model.dim
    train = D.load_clips(cfg.data, rep, fps, dim, cfg.data_limit)
    held = D.load_clips(cfg.heldout, rep, fps, dim, cfg.data_limit)
    if cfg.cmu and cfg.cmu_train:
        train += D.encode_motions(D.load_cmu(cmu_dir(cfg), cfg.cmu_train), rep, fps, "cmu")
    if cfg.humanml3d:
        train += D.load_humanml3d(cfg.humanml3d, "train", rep, fps)
    return (D.MotionWindows(train, cfg.window, cfg.stride),
            D.MotionWindows(held, cfg.window, cfg.window) if held else None)


# ---- checkpoints ---------------------------------------------------------------------------

def save_checkpoint(directory: Path, model: MSQTokenizer, opt: torch.optim.Optimizer,
                    ema: dict[str, torch.Tensor] | None, step: int, extra: dict) -> None:
    directory.mkdir(parents=True, exist_ok=True)
    groups = C.save_optimizer(directory / "optimizer.safetensors", opt)
    if ema is not None:
        with atomic_path(directory / "ema.safetensors") as tmp:
            save_file({k: v.contiguous() for k, v in ema.items()}, str(tmp))
    model.save_pretrained(directory)
    C.write_state(directory, {"step": step, "param_groups": groups, "torch_rng": C.rng_b64(),
                              **extra})


def load_checkpoint(directory: Path, model: MSQTokenizer, opt: torch.optim.Optimizer,
                    ema: dict[str, torch.Tensor] | None) -> dict:
    state = json.loads((directory / "state.json").read_text())
    model.load_state_dict(load_file(str(directory / "model.safetensors")))
    C.load_optimizer(directory / "optimizer.safetensors", opt, state["param_groups"])
    if ema is not None:
        ema.update(load_file(str(directory / "ema.safetensors")))
    torch.set_rng_state(C.state_from_b64(state["torch_rng"]))
    return state


def plot_curves(csv_path: Path, png_path: Path) -> None:
    C.plot_curves(csv_path, png_path, ("loss", "recon", "val_recon"),
                  ylabel="loss (normalised L1)")


# ---- the loop ------------------------------------------------------------------------------

@torch.no_grad()
def heldout_recon(model: MSQTokenizer, held: D.MotionWindows, limit: int = 256) -> float:
    was = model.training
    model.eval()
    feats, lengths = held.batch(range(min(limit, len(held))))
    total = sum(float(model(feats[a:a + 64], lengths[a:a + 64]).losses["recon"])
                * len(feats[a:a + 64]) for a in range(0, len(feats), 64))
    model.train(was)
    return total / len(feats)


def train(cfg: TrainConfig) -> Path:
    rank, world, device = C.init_distributed()
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    torch.use_deterministic_algorithms(True, warn_only=True)
    out = Path(cfg.out)
    tok_cfg = cfg.tokenizer
    if cfg.representation:
        tok_cfg = TokenizerConfig(**{**asdict(tok_cfg), "representation": cfg.representation})

    model = MSQTokenizer(tok_cfg)
    train_set, held = build_data(cfg, model)
    mean, std = D.feature_stats(train_set.clips, model.model_space)
    model.set_normalization(mean, std, eps=cfg.std_floor)
    model.to(device).train()
    net: nn.Module = _LossOnly(model)
    if world > 1:
        net = nn.parallel.DistributedDataParallel(net)
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, betas=tuple(cfg.betas),
                            weight_decay=cfg.weight_decay, foreach=False)
    ema = ({k: v.detach().clone() for k, v in model.state_dict().items()}
           if cfg.ema > 0 else None)
    step, t_spent = 0, 0.0
    if cfg.resume and (out / "ckpt" / "state.json").is_file():
        state = load_checkpoint(out / "ckpt", model, opt, ema)
        step, t_spent = int(state["step"]), float(state.get("elapsed_s", 0.0))
    per_epoch = D.batches_per_epoch(train_set, cfg.batch_size, world)
    if per_epoch == 0:
        raise ValueError(f"{len(train_set)} windows give no batch of {cfg.batch_size} per "
                         f"process x {world}; lower batch_size")
    lead = rank == 0
    csv = out / "metrics.csv"
    if lead:
        out.mkdir(parents=True, exist_ok=True)
        if step == 0 or not csv.is_file():
            csv.write_text("step,lr,loss,recon,commit,windows_per_s,elapsed_s,val_recon\n")
        print(f"train-tokenizer: {model.config.representation} {model.fps:g} fps, "
              f"{model.num_parameters()} parameters, {len(train_set)} train windows "
              f"({len(train_set.clips)} motions), {len(held) if held else 0} held-out windows, "
              f"{per_epoch} batches/epoch x {world} process(es); from step {step}", flush=True)

    def checkpoint() -> None:
        if not lead:
            return
        save_checkpoint(out / "ckpt", model, opt, ema, step,
                        {"epoch": step // per_epoch, "batch": step % per_epoch,
                         "elapsed_s": t_spent, "world": world, "config": _jsonable(cfg)})
        final = MSQTokenizer(model.config, preset=model.preset)
        final.load_state_dict(ema if ema is not None else model.state_dict())
        final.save_pretrained(out / "final")
        plot_curves(csv, out / "curves.png")

    bar = None
    if lead and cfg.progress:
        from tqdm import tqdm

        bar = tqdm(total=cfg.steps, initial=step, unit="step", dynamic_ncols=True,
                   mininterval=1.0)
    t_log, n_log = time.perf_counter(), 0
    t_start = time.perf_counter() - t_spent
    stop = False
    while step < cfg.steps and not stop:
        epoch = step // per_epoch
        for _, feats, lengths in D.iterate_batches(train_set, cfg.batch_size, cfg.seed, epoch,
                                                    step % per_epoch, rank, world):
            lr = lr_at(cfg, step)
            for g in opt.param_groups:
                g["lr"] = lr
            loss, recon, commit = net(feats.to(device), lengths.to(device))
            opt.zero_grad(set_to_none=True)
            loss.backward()
            if cfg.grad_clip > 0:
                nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
            opt.step()
            if ema is not None:
                with torch.no_grad():
                    for k, v in model.state_dict().items():
                        ema[k].mul_(cfg.ema).add_(v.detach(), alpha=1 - cfg.ema) \
                            if v.dtype.is_floating_point else ema[k].copy_(v)
            step += 1
            n_log += len(feats) * world
            t_spent = time.perf_counter() - t_start
            if bar is not None:
                bar.update(1)
            if lead and (step % cfg.log_every == 0 or step == cfg.steps):
                wps = n_log / max(time.perf_counter() - t_log, 1e-9)
                t_log, n_log = time.perf_counter(), 0
                val = ""
                if held is not None and cfg.eval_every and (step % cfg.eval_every == 0
                                                            or step == cfg.steps):
                    val = f"{heldout_recon(model, held):.5f}"
                with csv.open("a") as fh:
                    fh.write(f"{step},{lr:.3e},{float(loss.detach()):.5f},{float(recon):.5f},"
                             f"{float(commit):.5f},{wps:.1f},{t_spent:.1f},{val}\n")
                if bar is not None:
                    bar.set_postfix(loss=f"{float(loss.detach()):.4f}", win_s=f"{wps:.0f}",
                                    refresh=False)
            # stop_at pauses a run without changing its lr schedule (resume continues it)
            budget_hit = (cfg.max_minutes > 0 and t_spent > cfg.max_minutes * 60) or (
                0 < cfg.stop_at <= step)
            budget_hit = C.any_rank(budget_hit, world, device)  # all ranks stop together
            if step % cfg.save_every == 0 or step == cfg.steps or budget_hit:
                checkpoint()
            if step >= cfg.steps or budget_hit:
                stop = True
                break
    if bar is not None:
        bar.close()
    if lead and (out / "ckpt" / "state.json").is_file() is False:
        checkpoint()
    C.finish_distributed(model, world, lead, out)
    return out / "final"


def _jsonable(cfg: TrainConfig) -> dict:
    return json.loads(json.dumps(asdict(cfg), default=str))


def train_config(overrides: list[str]) -> TrainConfig:
    return compose("train/tokenizer", overrides, TrainConfig)


def main(overrides: list[str] | None = None) -> None:
    cfg = train_config(list(sys.argv[1:] if overrides is None else overrides))
    final = train(cfg)
    if int(os.environ.get("RANK", "0")) == 0:
        print(f"tokenizer written to {final}")


if __name__ == "__main__":
    main()
