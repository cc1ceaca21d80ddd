"""Train the MSQ tokenizer: `msq train-tokenizer data=DIR out=DIR steps=N [representation=...]`.

config -> data (windows, normalisation from the training set) -> model (+ DDP under torchrun)
-> AdamW -> `msq.train.loop.run_loop` (warm-up + cosine lr, Eq. 1 loss as the module computes
it, clipping, optional EMA, CSV log with the held-out recon loss, exact-resume checkpoints,
Ctrl-C and budget stops) -> the tokenizer to ship.

Folders (msq.train.loop): `out/ckpt/` the exact-resume checkpoint (plus `ema.safetensors` when
EMA is on; no pickle anywhere); `out/final/` the tokenizer to ship (the EMA weights when EMA is
on), written only when the run completed its `steps`; `out/latest/` the tokenizer of a run not
yet completed. N straight steps and N/2 + resume + N/2 give bit-identical weights on CPU.

Runs under `torchrun --nproc_per_node=N -m msq.train.train_tokenizer key=value ...` too: gloo on
CPU, nccl on GPU, each rank a DistributedSampler share; rank 0 alone writes files.
"""

from __future__ import annotations

import os
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path

import torch
from safetensors.torch import save_file
from torch import nn

from msq.checkpoint import CheckpointError, read_tensors
from msq.config import compose
from msq.tokenizer import MSQTokenizer, TokenizerConfig
from msq.train import data as D
from msq.train import loop as L
from msq.train.distributed import init_distributed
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
    init: str | None = None                         # tokenizer folder to start from (fine-tune)
    finetune: str = "all"                           # with init: all | decoder (ids unchanged)
    frozen_scales: int = 0                          # with init: first K scales keep their ids
    loss_weights: dict = field(default_factory=dict)  # with init: e.g. {drift_weight: 20}
    tokenizer: TokenizerConfig = field(default_factory=TokenizerConfig)


LOSS_WEIGHTS = ("commit_weight", "partial_weight", "velocity_weight", "root_weight",
                "drift_weight")
FINETUNE = ("all", "decoder")


def initial_model(cfg: TrainConfig, tok_cfg: TokenizerConfig) -> MSQTokenizer:
    """A new tokenizer of `tok_cfg`, or (`init`) the one in that folder with its weights and
    normalisation and the loss weights of `loss_weights`; `finetune=decoder` freezes everything
    but the decoder, so every motion keeps its ids (bundles trained on them stay valid) while
    the decoding improves; `frozen_scales=K` (with `finetune=all`) freezes the encoders and FSQ
    of the first K scales only, so their ids stay those of `init` (a transformer trained on them
    keeps its coarse tokens) while the finer scales learn what they missed."""
    if cfg.finetune not in FINETUNE:
        raise ValueError(f"finetune={cfg.finetune!r}: expected one of {list(FINETUNE)}")
    if not cfg.init:
        if cfg.finetune != "all" or cfg.loss_weights or cfg.frozen_scales:
            raise ValueError("finetune=, frozen_scales= and loss_weights= need init=DIR (the "
                             "tokenizer to start from)")
        return MSQTokenizer(tok_cfg)
    bad = sorted(set(cfg.loss_weights) - set(LOSS_WEIGHTS))
    if bad:
        raise ValueError(f"loss_weights: unknown {bad}; expected some of {list(LOSS_WEIGHTS)}")
    base = MSQTokenizer.from_pretrained(cfg.init)
    conf = TokenizerConfig(**{**asdict(base.config),
                              **{k: float(v) for k, v in cfg.loss_weights.items()}})
    model = MSQTokenizer(conf, preset=base.preset)
    model.load_state_dict(base.state_dict())
    k = cfg.frozen_scales
    if isinstance(k, bool) or not isinstance(k, int) or not 0 <= k < model.num_scales:
        raise ValueError(f"frozen_scales={k!r}: expected an integer in 0..{model.num_scales - 1} "
                         f"(the tokenizer {cfg.init} has {model.num_scales} scales; the last "
                         "must train)")
    if k and cfg.finetune != "all":
        raise ValueError(f"frozen_scales={k} goes with finetune=all (finetune=decoder already "
                         "freezes every scale)")
    if cfg.finetune == "decoder":
        for name, p in model.named_parameters():
            p.requires_grad_(name.startswith("decoder."))
    for module in [*model.encoders[:k], *model.quantizers[:k]]:
        module.requires_grad_(False)
    return model


class _LossOnly(nn.Module):
    """What DDP wraps: forward returns plain tensors, so gradient hooks see all outputs."""

    def __init__(self, model: MSQTokenizer) -> None:
        super().__init__()
        self.model = model

    def forward(self, feats: torch.Tensor, lengths: torch.Tensor) -> dict[str, torch.Tensor]:
        out = self.model(feats, lengths)
        return {"loss": out.loss, "recon": out.losses["recon"].detach(),
                "commit": out.losses["commit"].detach()}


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


@torch.no_grad()
def heldout_recon(model: MSQTokenizer, held: D.MotionWindows, limit: int = 256) -> float:
    was = model.training
    model.eval()
    feats, lengths = held.batch(range(min(limit, len(held))))
    total = sum(float(model(feats[a:a + 64], lengths[a:a + 64]).losses["recon"])
                * len(feats[a:a + 64]) for a in range(0, len(feats), 64))
    model.train(was)
    return total / len(feats)


class EMA:
    """Exponential moving average of a model's state (`decay` per step; integer buffers are
    copied), saved as `ema.safetensors` in the resume checkpoint."""

    FILE = "ema.safetensors"

    def __init__(self, model: nn.Module, decay: float) -> None:
        self.model, self.decay = model, decay
        self.state = {k: v.detach().clone() for k, v in model.state_dict().items()}
        # frozen parameters (a decoder-only fine-tune) are copied: an average of a constant
        # is that constant only up to float rounding, and a frozen encoder must keep its ids
        self.frozen = {k for k, p in model.named_parameters() if not p.requires_grad}

    @torch.no_grad()
    def update(self) -> None:
        for k, v in self.model.state_dict().items():
            if v.dtype.is_floating_point and k not in self.frozen:
                self.state[k].mul_(self.decay).add_(v.detach(), alpha=1 - self.decay)
            else:
                self.state[k].copy_(v)

    def save(self, folder: Path) -> dict:
        with atomic_path(folder / self.FILE) as tmp:
            save_file({k: v.contiguous() for k, v in self.state.items()}, str(tmp))
        return {}

    def load(self, folder: Path, state: dict) -> None:
        tensors = read_tensors(folder / self.FILE, f"the EMA of {len(self.state)} tensors")
        if tensors.keys() != self.state.keys() or any(
                tensors[k].shape != v.shape for k, v in self.state.items()):
            raise CheckpointError(f"{folder / self.FILE}: the EMA tensors do not match this "
                                  "run's model (another model configuration)")
        for k, v in tensors.items():
            self.state[k].copy_(v)


def train(cfg: TrainConfig) -> Path:
    """Train (or resume) a tokenizer; returns the exported folder (out/final when complete)."""
    L.check_settings(cfg)
    tok_cfg = cfg.tokenizer
    if cfg.representation:
        tok_cfg = TokenizerConfig(**{**asdict(tok_cfg), "representation": cfg.representation})
    from msq.representation import available_representations

    if tok_cfg.representation not in available_representations():
        key = "representation" if cfg.representation else "tokenizer.representation"
        raise ValueError(f"{key}={tok_cfg.representation!r}: expected one of "
                         f"{available_representations()}")
    for key in ("window", "stride"):
        if getattr(cfg, key) < 1:
            raise ValueError(f"{key}={getattr(cfg, key)}: expected at least 1 frame")
    if not 0 <= cfg.ema < 1:
        raise ValueError(f"ema={cfg.ema}: expected a decay in [0, 1) (0 = off)")
    L.check_fields(tok_cfg, "tokenizer.", positive=("width", "depth", "latent_dim",
                                                     "dilation_growth"),
                   non_negative=("commit_weight", "partial_weight", "velocity_weight",
                                 "root_weight", "drift_weight"))
    L.check_fields(cfg, non_negative=("std_floor",))
    dist = init_distributed()
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    torch.use_deterministic_algorithms(True, warn_only=True)

    model = initial_model(cfg, tok_cfg)
    train_set, held = build_data(cfg, model)
    longest = max(len(c.features) for c in train_set.clips)
    if cfg.window > longest:  # most likely frames taken for another unit; said before step 0
        raise ValueError(f"window={cfg.window} frames is longer than every training motion "
                         f"(the longest has {longest} frames at {model.fps:g} fps); lower "
                         "window= (frames at the tokenizer's rate)")
    if not cfg.init:  # a fine-tune keeps the statistics its ids were made with
        mean, std = D.feature_stats(train_set.clips, model.model_space)
        model.set_normalization(mean, std, eps=cfg.std_floor)
    model.to(dist.device).train()
    net: nn.Module = _LossOnly(model)
    if dist.world > 1:
        net = nn.parallel.DistributedDataParallel(net)
    opt = torch.optim.AdamW([p for p in model.parameters() if p.requires_grad], lr=cfg.lr,
                            betas=tuple(cfg.betas),
                            weight_decay=cfg.weight_decay, foreach=False)
    ema = EMA(model, cfg.ema) if cfg.ema > 0 else None

    def batches(epoch: int, skip: int, rank: int, world: int):
        for _, feats, lengths in D.iterate_batches(train_set, cfg.batch_size, cfg.seed, epoch,
                                                    skip, rank, world):
            yield feats.to(dist.device), lengths.to(dist.device)

    def export(folder: Path, progress: L.Progress) -> None:
        final = MSQTokenizer(model.config, preset=model.preset)
        final.load_state_dict(ema.state if ema is not None else model.state_dict())
        final.save_pretrained(folder)

    hooks = L.LoopHooks(
        batches=batches,
        per_epoch=L.batches_per_epoch(len(train_set), cfg.batch_size, dist.world, "windows"),
        loss=lambda b: net(*b), export=export, columns=("loss", "recon", "commit"),
        unit="windows", count=lambda b: len(b[0]),
        evaluate=(lambda: {"val_recon": heldout_recon(model, held)}) if held else None,
        val_columns=("val_recon",), after_step=ema.update if ema else None,
        save_extra=ema.save if ema else None, load_extra=ema.load if ema else None,
        curves=("loss", "recon", "val_recon"), curves_label="loss (normalised L1)",
        summary=f"{model.config.representation} {model.fps:g} fps, {model.num_parameters()} "
                f"parameters, {len(train_set)} train windows ({len(train_set.clips)} motions), "
                f"{len(held) if held else 0} held-out windows")
    return L.run_loop(cfg, "train-tokenizer", model, opt, hooks, dist).export


def train_config(overrides: list[str]) -> TrainConfig:
    return compose("train/tokenizer", overrides, TrainConfig)


def main(overrides: list[str] | None = None) -> None:
    cfg = train_config(list(sys.argv[1:] if overrides is None else overrides))
    final = train(cfg)
    if int(os.environ.get("RANK", "0")) == 0:
        print(f"tokenizer written to {final}")


if __name__ == "__main__":
    main()
