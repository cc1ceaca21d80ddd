"""Train the masked transformer: `msq train-transformer data=DIR out=DIR steps=N [task=t2m|edit]`.

config -> frozen tokenizer (checkpoint) -> token pairs (msq.train.tokens: motions tokenized once,
captions embedded once, both cached under out/cache) -> MaskedTransformer + LengthEstimator (+ DDP
under torchrun) -> one AdamW over both, warm-up + cosine lr -> loop: training_loss (cosine
masking, BERT corruption, masked positions only, condition dropout) + length_weight x the
length estimator's cross-entropy on the same captions, run by `msq.train.loop.run_loop` (CSV
with the held-out masked-token loss and accuracy, exact-resume checkpoints, Ctrl-C and budget
stops) -> the loadable bundle (save_generator): `out/final` once the run completed its steps,
`out/latest` before.

Checkpoint `out/ckpt/` (msq.train.resume): `model.safetensors` (transformer + length estimator,
prefixed `transformer.` / `length.`), `optimizer.safetensors`, `state.json` (with the masking
generator's state beside the torch RNG). N straight steps and N/2 + resume + N/2 give
bit-identical weights on CPU. Edit mode (task=edit) turns on `transformer.source_motion`.
"""

from __future__ import annotations

import os
import sys
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import torch
from torch import nn

from msq.checkpoint import CheckpointError
from msq.config import compose
from msq.length import LengthConfig, LengthEstimator
from msq.masking import mask_tokens
from msq.tokenizer import MSQTokenizer
from msq.train import loop as L
from msq.train import resume as R
from msq.train.distributed import init_distributed
from msq.train.tokens import TASKS, TokenBatch, TokenPairs, build_pairs
from msq.transformer import MaskedTransformer, TransformerConfig, training_loss
from msq.transformer_io import Generator, load_generator, save_generator


@dataclass
class TrainConfig:
    """configs/train/transformer.yaml."""

    tokenizer: str = "checkpoints/msq-h3d263"     # tokenizer checkpoint folder (frozen)
    init: str | None = None                       # generator bundle to start from (fine-tune)
    data: str | None = "outputs/captions/train"   # Motion NPZ folder (t2m) or triplets (edit)
    heldout: str | None = "outputs/captions/heldout"
    data_limit: int | None = None                 # first N files only (tests)
    task: str = "t2m"                             # t2m | edit
    text_model: str | None = None                 # local text-encoder folder; None = MiniLM
    max_frames: int = 196                         # crop length (frames at the tokenizer's fps)
    crop_stride: int = 98                         # fixed crops of longer motions every N frames
    out: str = "outputs/train_transformer"
    steps: int = 4000
    batch_size: int = 32                          # per process
    lr: float = 2e-4
    min_lr: float = 1e-5
    warmup: int = 200
    weight_decay: float = 0.01
    betas: list[float] = field(default_factory=lambda: [0.9, 0.99])
    grad_clip: float = 1.0
    length_weight: float = 0.1                    # weight of the length estimator's loss
    seed: int = 0
    threads: int = 0
    log_every: int = 10
    eval_every: int = 200
    eval_limit: int = 256                         # held-out pairs evaluated
    save_every: int = 200
    max_minutes: float = 0.0
    stop_at: int = 0
    resume: bool = True
    progress: bool = True
    transformer: TransformerConfig = field(default_factory=TransformerConfig)
    length: LengthConfig = field(default_factory=LengthConfig)


class _Net(nn.Module):
    """What DDP wraps: both models, one forward giving plain loss tensors."""

    def __init__(self, transformer: MaskedTransformer, length: LengthEstimator) -> None:
        super().__init__()
        self.transformer, self.length = transformer, length

    def forward(self, batch: TokenBatch, gen: torch.Generator, length_weight: float
                ) -> dict[str, torch.Tensor]:
        tok, _ = training_loss(self.transformer, batch.ids, batch.cond, gen)
        ln = self.length.loss(batch.cond.text, batch.frames)
        return {"loss": tok + length_weight * ln, "token_loss": tok.detach(),
                "length_loss": ln.detach()}


def _to(batch: TokenBatch, device: torch.device) -> TokenBatch:
    c = batch.cond
    mv = (lambda x: None if x is None else x.to(device))  # noqa: E731
    cond = replace(c, text=mv(c.text), words=mv(c.words), words_mask=mv(c.words_mask),
                   source=None if c.source is None else [s.to(device) for s in c.source])
    return TokenBatch([t.to(device) for t in batch.ids], cond, batch.frames.to(device))


def iterate(data: TokenPairs, batch_size: int, seed: int, epoch: int, skip: int, rank: int,
            world: int):
    """This rank's batches of one epoch from batch `skip` on (the (seed, epoch) permutation)."""
    sampler = torch.utils.data.DistributedSampler(data, num_replicas=world, rank=rank,
                                                  shuffle=True, seed=seed, drop_last=True)
    sampler.set_epoch(epoch)
    order = list(sampler)
    for b in range(skip, len(order) // batch_size):
        yield data.batch(order[b * batch_size:(b + 1) * batch_size])


@torch.no_grad()
def heldout_metrics(model: MaskedTransformer, length: LengthEstimator, held: TokenPairs,
                    limit: int = 256, seed: int = 1234) -> dict[str, float]:
    """Masked-token loss and accuracy (fixed masks from `seed`, no condition dropout) and the
    length estimator's exact-step accuracy on the first `limit` held-out pairs."""
    was = model.training, length.training
    model.eval()
    length.eval()
    dev = next(model.parameters()).device
    gen = torch.Generator(device=dev).manual_seed(seed)
    total = hits = count = 0.0
    len_hits = n = 0.0
    idx = list(range(min(limit, len(held))))
    for a in range(0, len(idx), 64):
        b = _to(held.batch(idx[a:a + 64]), dev)
        masked = mask_tokens(b.ids, model.codebook_sizes, gen)
        logits = model(masked.inputs, b.cond)
        for lg, tg, m in zip(logits, b.ids, masked.loss_mask, strict=True):
            if m.any():
                total += float(nn.functional.cross_entropy(lg[m], tg[m], reduction="sum"))
                hits += float((lg[m].argmax(-1) == tg[m]).sum())
                count += int(m.sum())
        len_hits += float(length.accuracy(b.cond.text, b.frames)) * len(b.frames)
        n += len(b.frames)
    model.train(was[0])
    length.train(was[1])
    return {"val_loss": total / max(count, 1), "val_acc": hits / max(count, 1),
            "val_len_acc": len_hits / max(n, 1)}


def _model_configs(cfg: TrainConfig, tokenizer: MSQTokenizer
                   ) -> tuple[TransformerConfig, LengthConfig]:
    if cfg.task not in TASKS:
        raise ValueError(f"task must be {' or '.join(map(repr, TASKS))}, got {cfg.task!r}")
    steps = -(-cfg.max_frames // tokenizer.downsample)
    tcfg = replace(cfg.transformer, codebook_sizes=list(tokenizer.codebook_sizes),
                   source_motion=cfg.transformer.source_motion or cfg.task == "edit",
                   max_steps=max(cfg.transformer.max_steps, steps))
    lcfg = replace(cfg.length, text_dim=tcfg.text_dim, downsample=tokenizer.downsample,
                   max_steps=steps, max_frames=min(cfg.length.max_frames, cfg.max_frames))
    return tcfg, lcfg


def start_from(net: nn.Module, bundle: str, tcfg: TransformerConfig, lcfg: LengthConfig
               ) -> None:
    """Load a generator bundle's transformer and length estimator into `net` (a fine-tune: its
    tokenizer may differ, e.g. a fine-tuned one, but the architectures must be the same)."""
    base = load_generator(bundle)
    for name, have, want in (("transformer", base.transformer.config, tcfg),
                             ("length", base.length and base.length.config, lcfg)):
        if have is None:
            raise CheckpointError(f"init={bundle}: the bundle has no {name} to start from")
        diff = {k: (v, asdict(want)[k]) for k, v in asdict(have).items() if asdict(want)[k] != v}
        if diff:
            raise CheckpointError(f"init={bundle}: its {name} differs from this run's in "
                                  + ", ".join(f"{k} ({a} vs {b})" for k, (a, b) in diff.items())
                                  + "; set the run's options to the bundle's")
    net.transformer.load_state_dict(base.transformer.state_dict())
    net.length.load_state_dict(base.length.state_dict())


class MaskRNG:
    """The masking generator's state in the resume checkpoint (beside the torch RNG)."""

    def __init__(self, gen: torch.Generator) -> None:
        self.gen = gen

    def save(self, folder: Path) -> dict:
        return {"mask_rng": R.state_b64(self.gen.get_state())}

    def load(self, folder: Path, state: dict) -> None:
        try:
            self.gen.set_state(R.state_from_b64(state["mask_rng"]))
        except (KeyError, TypeError, ValueError, RuntimeError) as err:
            raise CheckpointError(f"{folder / R.STATE_NAME}: no usable 'mask_rng' ({err!r}); "
                                  "expected the masking generator's state") from None


def train(cfg: TrainConfig) -> Path:
    """Train (or resume) the transformer; returns the exported bundle (out/final when
    complete)."""
    L.check_settings(cfg)
    L.check_fields(cfg, positive=("max_frames", "crop_stride", "eval_limit"),
                   non_negative=("length_weight",))
    L.check_fields(cfg.transformer, "transformer.", positive=("width", "depth", "heads",
                                                               "ff_mult", "max_steps"),
                   fractions=("dropout", "cond_drop"))
    if cfg.transformer.width % cfg.transformer.heads:
        raise ValueError(f"transformer.width={cfg.transformer.width} is not a multiple of "
                         f"transformer.heads={cfg.transformer.heads}")
    L.check_fields(cfg.length, "length.", positive=("hidden", "min_frames", "max_frames"),
                   fractions=("dropout",))
    if cfg.transformer.position not in ("sinusoidal", "learned"):  # before the token caches
        raise ValueError(f"transformer.position={cfg.transformer.position!r}: expected "
                         "sinusoidal or learned")
    if cfg.task not in TASKS:
        raise ValueError(f"task={cfg.task!r}: expected one of {list(TASKS)}")
    tool = "tools/make_edit_corpus.py" if cfg.task == "edit" else "tools/make_caption_corpus.py"
    for key in ("data", "heldout"):  # both folders exist before the tokenizer is loaded
        folder = getattr(cfg, key)
        if folder and not Path(folder).is_dir():
            raise FileNotFoundError(f"{key}={folder}: token data folder not found (make one "
                                    f"with {tool} --out FOLDER)")
    dist = init_distributed()
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    torch.use_deterministic_algorithms(True, warn_only=True)
    out = Path(cfg.out)
    lead = dist.rank == 0
    tokenizer = MSQTokenizer.from_pretrained(cfg.tokenizer)
    tcfg, lcfg = _model_configs(cfg, tokenizer)

    def pairs(folder: str) -> TokenPairs:
        return build_pairs(folder, tokenizer, cfg.task, out / "cache", max_frames=cfg.max_frames,
                           crop_stride=cfg.crop_stride, text_model=cfg.text_model,
                           words=tcfg.text_words, limit=cfg.data_limit)

    if not cfg.data:
        raise ValueError("data= is required: a folder of captioned Motion NPZ files (t2m) or of "
                         "edit triplets (edit)")
    if dist.world > 1 and not lead:  # rank 0 fills the caches first, the others read them
        torch.distributed.barrier()
    train_set = pairs(cfg.data)
    held = pairs(cfg.heldout) if cfg.heldout else None
    if dist.world > 1 and lead:
        torch.distributed.barrier()

    torch.manual_seed(cfg.seed)
    net = _Net(MaskedTransformer(tcfg), LengthEstimator(lcfg)).to(dist.device).train()
    if cfg.init:
        start_from(net, cfg.init, tcfg, lcfg)
    model, length = net.transformer, net.length
    # masks differ between ranks (their own data), but every rank's stream is reproducible
    gen = torch.Generator(device=dist.device).manual_seed(cfg.seed * 1000 + dist.rank)
    torch.manual_seed(cfg.seed + dist.rank)  # dropout
    # a scale with no masked token on one rank leaves its head without a gradient there
    ddp: nn.Module = (nn.parallel.DistributedDataParallel(net, find_unused_parameters=True)
                      if dist.world > 1 else net)
    opt = torch.optim.AdamW(net.parameters(), lr=cfg.lr, betas=tuple(cfg.betas),
                            weight_decay=cfg.weight_decay, foreach=False)
    mask_rng = MaskRNG(gen)

    def batches(epoch: int, skip: int, rank: int, world: int):
        for batch in iterate(train_set, cfg.batch_size, cfg.seed, epoch, skip, rank, world):
            yield _to(batch, dist.device)

    def export(folder: Path, progress: L.Progress) -> None:
        meta = {"task": cfg.task, "fps": tokenizer.fps, "max_frames": cfg.max_frames,
                "training": {"step": progress.step, "steps": cfg.steps,
                             "elapsed_s": round(progress.elapsed_s, 1),
                             "train_pairs": len(train_set), "data": cfg.data,
                             **progress.evaluated}}
        save_generator(folder, Generator(model, tokenizer, length, cfg.text_model, meta))

    hooks = L.LoopHooks(
        batches=batches,
        per_epoch=L.batches_per_epoch(len(train_set), cfg.batch_size, dist.world,
                                      "training pairs"),
        loss=lambda b: ddp(b, gen, cfg.length_weight), export=export,
        columns=("loss", "token_loss", "length_loss"), unit="samples",
        count=lambda b: len(b.frames),
        evaluate=(lambda: heldout_metrics(model, length, held, cfg.eval_limit)) if held else None,
        val_columns=("val_loss", "val_acc", "val_len_acc"),
        save_extra=mask_rng.save, load_extra=mask_rng.load,
        curves=("token_loss", "val_loss"), curves_label="masked-token cross-entropy",
        summary=f"task {cfg.task}, {model.num_parameters()} parameters (width {tcfg.width}, "
                f"depth {tcfg.depth}), {len(train_set)} train pairs ({train_set.num_clips} "
                f"clips), {len(held) if held else 0} held-out pairs")
    return L.run_loop(cfg, "train-transformer", net, opt, hooks, dist).export


def train_config(overrides: list[str]) -> TrainConfig:
    # configs/tokenizer/ is a hydra group, so hydra would read `tokenizer=DIR` as a group choice;
    # the checkpoint folder is applied after composing instead
    tok = [o.split("=", 1)[1] for o in overrides if o.startswith("tokenizer=")]
    cfg = compose("train/transformer", [o for o in overrides if not o.startswith("tokenizer=")],
                  TrainConfig)
    return replace(cfg, tokenizer=tok[-1]) if tok else cfg


def main(overrides: list[str] | None = None) -> None:
    cfg = train_config(list(sys.argv[1:] if overrides is None else overrides))
    final = train(cfg)
    if int(os.environ.get("RANK", "0")) == 0:
        print(f"generator written to {final}")


if __name__ == "__main__":
    main()
