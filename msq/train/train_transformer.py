"""Train the masked transformer: `msq train-transformer data=DIR out=DIR steps=N [task=t2m|edit]`.

config -> frozen tokenizer (checkpoint) -> token pairs (msq.train.tokens: motions tokenized once,
captions embedded once, both cached under out/cache) -> MaskedTransformer + LengthEstimator (+ DDP
under torchrun) -> one AdamW over both, warm-up + cosine lr -> loop: training_loss (cosine
masking, BERT corruption, masked positions only, condition dropout) + length_weight x the
length estimator's cross-entropy on the same captions -> CSV (with the held-out masked-token loss
and accuracy), exact-resume checkpoints, and the loadable bundle out/final (save_generator).

Checkpoint `out/ckpt/`: `model.safetensors` (transformer + length estimator, prefixed
`transformer.` / `length.`), `optimizer.safetensors`, `state.json` (step, data position, param
groups, the torch RNG and the masking generator's state). The lr is a pure function of the step
and the data order of (seed, epoch), so N straight steps and N/2 + resume + N/2 give
bit-identical weights on CPU. Edit mode (task=edit) turns on `transformer.source_motion`.
"""

from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import torch
from safetensors.torch import load_file, save_file
from torch import nn

from msq.config import compose
from msq.length import LengthConfig, LengthEstimator
from msq.masking import mask_tokens
from msq.tokenizer import MSQTokenizer
from msq.train import loop as C
from msq.train.tokens import TokenBatch, TokenPairs, build_pairs
from msq.transformer import MaskedTransformer, TransformerConfig, training_loss
from msq.transformer_io import Generator, save_generator
from msq_hsi.atomic import atomic_path


@dataclass
class TrainConfig:
    """configs/train/transformer.yaml."""

    tokenizer: str = "checkpoints/msq-h3d263"     # tokenizer checkpoint folder (frozen)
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
                ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        tok, _ = training_loss(self.transformer, batch.ids, batch.cond, gen)
        ln = self.length.loss(batch.cond.text, batch.frames)
        return tok + length_weight * ln, tok.detach(), ln.detach()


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


def save_checkpoint(directory: Path, net: _Net, opt: torch.optim.Optimizer,
                    gen: torch.Generator, step: int, extra: dict) -> None:
    directory.mkdir(parents=True, exist_ok=True)
    groups = C.save_optimizer(directory / "optimizer.safetensors", opt)
    with atomic_path(directory / "model.safetensors") as tmp:
        save_file({k: v.detach().cpu().contiguous() for k, v in net.state_dict().items()},
                  str(tmp))
    C.write_state(directory, {"step": step, "param_groups": groups, "torch_rng": C.rng_b64(),
                              "mask_rng": C.state_b64(gen.get_state()), **extra})


def load_checkpoint(directory: Path, net: _Net, opt: torch.optim.Optimizer,
                    gen: torch.Generator) -> dict:
    state = json.loads((directory / "state.json").read_text())
    dev = next(net.parameters()).device
    net.load_state_dict({k: v.to(dev) for k, v in
                         load_file(str(directory / "model.safetensors")).items()})
    C.load_optimizer(directory / "optimizer.safetensors", opt, state["param_groups"])
    torch.set_rng_state(C.state_from_b64(state["torch_rng"]))
    gen.set_state(C.state_from_b64(state["mask_rng"]))
    return state


def _model_configs(cfg: TrainConfig, tokenizer: MSQTokenizer
                   ) -> tuple[TransformerConfig, LengthConfig]:
    if cfg.task not in ("t2m", "edit"):
        raise ValueError(f"task must be 't2m' or 'edit', got {cfg.task!r}")
    steps = -(-cfg.max_frames // tokenizer.downsample)
    tcfg = replace(cfg.transformer, codebook_sizes=list(tokenizer.codebook_sizes),
                   source_motion=cfg.transformer.source_motion or cfg.task == "edit",
                   max_steps=max(cfg.transformer.max_steps, steps))
    lcfg = replace(cfg.length, text_dim=tcfg.text_dim, downsample=tokenizer.downsample,
                   max_steps=steps, max_frames=min(cfg.length.max_frames, cfg.max_frames))
    return tcfg, lcfg


def train(cfg: TrainConfig) -> Path:
    rank, world, device = C.init_distributed()
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    torch.use_deterministic_algorithms(True, warn_only=True)
    out = Path(cfg.out)
    lead = rank == 0
    tokenizer = MSQTokenizer.from_pretrained(cfg.tokenizer)
    tcfg, lcfg = _model_configs(cfg, tokenizer)

    def pairs(folder: str) -> TokenPairs:
        return build_pairs(folder, tokenizer, cfg.task, out / "cache", max_frames=cfg.max_frames,
                           crop_stride=cfg.crop_stride, text_model=cfg.text_model,
                           words=tcfg.text_words, limit=cfg.data_limit)

    if not cfg.data:
        raise ValueError("data= is required: a folder of captioned Motion NPZ files (t2m) or of "
                         "edit triplets (edit)")
    if world > 1 and not lead:  # rank 0 fills the caches first, the others read them
        torch.distributed.barrier()
    train_set = pairs(cfg.data)
    held = pairs(cfg.heldout) if cfg.heldout else None
    if world > 1 and lead:
        torch.distributed.barrier()

    torch.manual_seed(cfg.seed)
    net = _Net(MaskedTransformer(tcfg), LengthEstimator(lcfg)).to(device).train()
    model, length = net.transformer, net.length
    # masks differ between ranks (their own data), but every rank's stream is reproducible
    gen = torch.Generator(device=device).manual_seed(cfg.seed * 1000 + rank)
    torch.manual_seed(cfg.seed + rank)  # dropout
    # a scale with no masked token on one rank leaves its head without a gradient there
    ddp: nn.Module = (nn.parallel.DistributedDataParallel(net, find_unused_parameters=True)
                      if world > 1 else net)
    opt = torch.optim.AdamW(net.parameters(), lr=cfg.lr, betas=tuple(cfg.betas),
                            weight_decay=cfg.weight_decay, foreach=False)
    step, t_spent = 0, 0.0
    if cfg.resume and (out / "ckpt" / "state.json").is_file():
        state = load_checkpoint(out / "ckpt", net, opt, gen)
        step, t_spent = int(state["step"]), float(state.get("elapsed_s", 0.0))
    per_epoch = (len(train_set) // world) // cfg.batch_size
    if per_epoch == 0:
        raise ValueError(f"{len(train_set)} training pairs give no batch of {cfg.batch_size} "
                         f"per process x {world}; lower batch_size")
    csv = out / "metrics.csv"
    if lead:
        out.mkdir(parents=True, exist_ok=True)
        if step == 0 or not csv.is_file():
            csv.write_text("step,lr,loss,token_loss,length_loss,samples_per_s,elapsed_s,"
                           "val_loss,val_acc,val_len_acc\n")
        print(f"train-transformer: task {cfg.task}, {model.num_parameters()} parameters "
              f"(width {tcfg.width}, depth {tcfg.depth}), {len(train_set)} train pairs "
              f"({train_set.num_clips} clips), {len(held) if held else 0} held-out pairs, "
              f"{per_epoch} batches/epoch x {world} process(es); from step {step}", flush=True)
    summary: dict = {}

    def checkpoint() -> None:
        if not lead:
            return
        save_checkpoint(out / "ckpt", net, opt, gen, step,
                        {"epoch": step // per_epoch, "batch": step % per_epoch,
                         "elapsed_s": t_spent, "world": world,
                         "config": json.loads(json.dumps(asdict(cfg), default=str))})
        meta = {"task": cfg.task, "fps": tokenizer.fps, "max_frames": cfg.max_frames,
                "training": {"step": step, "steps": cfg.steps, "elapsed_s": round(t_spent, 1),
                             "train_pairs": len(train_set), "data": cfg.data, **summary}}
        save_generator(out / "final", Generator(model, tokenizer, length, cfg.text_model, meta))
        C.plot_curves(csv, out / "curves.png", ("token_loss", "val_loss"),
                      ylabel="masked-token cross-entropy")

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
        for batch in iterate(train_set, cfg.batch_size, cfg.seed, epoch, step % per_epoch,
                             rank, world):
            lr = C.lr_at(cfg, step)
            for g in opt.param_groups:
                g["lr"] = lr
            loss, tok, ln = ddp(_to(batch, device), gen, cfg.length_weight)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            if cfg.grad_clip > 0:
                nn.utils.clip_grad_norm_(net.parameters(), cfg.grad_clip)
            opt.step()
            step += 1
            n_log += len(batch.frames) * world
            t_spent = time.perf_counter() - t_start
            if bar is not None:
                bar.update(1)
            if lead and (step % cfg.log_every == 0 or step == cfg.steps):
                sps = n_log / max(time.perf_counter() - t_log, 1e-9)
                t_log, n_log = time.perf_counter(), 0
                val = ",,"
                if held is not None and cfg.eval_every and (step % cfg.eval_every == 0
                                                            or step == cfg.steps):
                    summary.update(heldout_metrics(model, length, held, cfg.eval_limit))
                    val = ",".join(f"{summary[k]:.5f}" for k in
                                   ("val_loss", "val_acc", "val_len_acc"))
                with csv.open("a") as fh:
                    fh.write(f"{step},{lr:.3e},{float(loss.detach()):.5f},{float(tok):.5f},"
                             f"{float(ln):.5f},{sps:.1f},{t_spent:.1f},{val}\n")
                if bar is not None:
                    bar.set_postfix(loss=f"{float(tok):.3f}", samples_s=f"{sps:.1f}",
                                    refresh=False)
            budget_hit = (cfg.max_minutes > 0 and t_spent > cfg.max_minutes * 60) or (
                0 < cfg.stop_at <= step)
            budget_hit = C.any_rank(budget_hit, world, device)
            if step % cfg.save_every == 0 or step == cfg.steps or budget_hit:
                t_save = time.perf_counter()
                checkpoint()
                t_log += time.perf_counter() - t_save  # saving is not training throughput
            if step >= cfg.steps or budget_hit:
                stop = True
                break
    if bar is not None:
        bar.close()
    if lead and not (out / "final" / "config.json").is_file():
        checkpoint()
    C.finish_distributed(net, world, lead, out)
    return out / "final"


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
