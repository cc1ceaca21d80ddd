"""Train the text-motion evaluator: `python -m msq.eval.train_evaluator data=DIR heldout=DIR out=DIR
steps=N threads=1 max_minutes=15`.

nanoGPT-style, top to bottom: config -> data (Motion NPZ folders whose `text` holds captions,
one a line, the first canonical; h3d263 at 20 fps; captions embedded once by the frozen
TextEncoder) -> model -> AdamW, warm-up + cosine lr -> loop (symmetric InfoNCE, clipping, CSV log,
held-out R-precision, exact-resume checkpoints) -> `out/` holds the evaluator to ship
(`model.safetensors` + `config.json` with the normalisation stats) and `metrics.csv`.

Each step draws its batch from the (seed, epoch) permutation of the motions and its crops and
captions from a generator seeded by (seed, step), so resume is exact: the data a step sees is a
pure function of the step. The resume checkpoint (weights, AdamW state, RNG, step) goes to
`ckpt` (default `out/ckpt`; point it elsewhere to keep the shipped folder small).
`max_minutes` counts wall time from the start of the run, data preparation included.
"""

from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn

from msq.config import compose
from msq.eval import metrics as M
from msq.eval.evaluator import pad_features, save_evaluator
from msq.eval.model import EvaluatorConfig, TextMotionEvaluator
from msq.train import data as D
from msq.train.train_tokenizer import load_checkpoint, save_checkpoint


@dataclass
class EvalTrainConfig:
    """configs/eval/evaluator.yaml."""

    data: str = "outputs/captions/train"
    heldout: str | None = "outputs/captions/heldout"
    data_limit: int | None = None
    text_model: str | None = None     # TextEncoder folder; None = MiniLM default
    out: str = "outputs/train_eval"
    ckpt: str | None = None           # resume folder; None = out/ckpt
    max_frames: int = 196             # crop length (9.8 s at 20 fps, HumanML3D's maximum)
    steps: int = 3000
    batch_size: int = 64
    lr: float = 5e-4
    min_lr: float = 2e-5
    warmup: int = 100
    weight_decay: float = 0.01
    grad_clip: float = 1.0
    seed: int = 0
    threads: int = 0                  # torch threads; 0 = leave torch's default
    log_every: int = 10
    eval_every: int = 200
    eval_repeats: int = 5             # shuffles of the held-out R-precision
    save_every: int = 200
    max_minutes: float = 0.0          # wall budget from the start; stop and save after it
    resume: bool = True
    model: EvaluatorConfig = field(default_factory=EvaluatorConfig)


@dataclass
class CaptionedSet:
    """Encoded motions with their captions: `clips[i] (T_i, 263)`, `captions[i]` indices
    into `sentences (C, 384)` (caption 0 = canonical), `texts` the C unique captions."""

    names: list[str]
    clips: list[np.ndarray]
    captions: list[list[int]]
    texts: list[str]
    sentences: torch.Tensor


def load_captioned(folder: str, cfg: EvalTrainConfig, encoder) -> CaptionedSet:
    """Motions of `folder` with at least one caption, as h3d263 at the evaluator's fps."""
    motions = [m for m in D.load_motion_folder(folder, cfg.data_limit) if m.text.strip()]
    if not motions:
        raise ValueError(f"{folder}: no motion has a caption in its `text`")
    caps = {m.meta["name"]: [c.strip() for c in m.text.split("\n") if c.strip()]
            for m in motions}
    clips = D.encode_motions(motions, "h3d263", cfg.model.fps, "captioned")
    if not clips:
        raise ValueError(f"{folder}: every motion is too short to encode (< 8 frames)")
    texts = sorted({c for clip in clips for c in caps[clip.name]})
    index = {t: i for i, t in enumerate(texts)}
    sentences = torch.cat([encoder.encode(texts[a:a + 256])[0]
                           for a in range(0, len(texts), 256)])
    return CaptionedSet([c.name for c in clips], [c.features for c in clips],
                        [[index[t] for t in caps[c.name]] for c in clips], texts, sentences)


def make_batch(data: CaptionedSet, items: np.ndarray, max_frames: int,
               gen: np.random.Generator | None) -> tuple[torch.Tensor, torch.Tensor,
                                                         torch.Tensor]:
    """`(feats (B, T, 263), lengths (B,), sentence (B, 384))`: with `gen` a random crop and a
    random caption per motion (training); without, the first frames and caption 0 (eval)."""
    crops, sent = [], []
    for i in items:
        clip, caps = data.clips[i], data.captions[i]
        start = int(gen.integers(0, len(clip) - max_frames + 1)) \
            if gen is not None and len(clip) > max_frames else 0
        crops.append(clip[start:start + max_frames])
        sent.append(caps[int(gen.integers(len(caps)))] if gen is not None else caps[0])
    feats, lengths = pad_features(crops)
    return torch.from_numpy(feats), torch.from_numpy(lengths), data.sentences[sent]


def lr_at(cfg: EvalTrainConfig, step: int) -> float:
    """Linear warm-up to `lr`, then cosine down to `min_lr` at `steps`."""
    if step < cfg.warmup:
        return cfg.lr * (step + 1) / cfg.warmup
    frac = min(1.0, (step - cfg.warmup) / max(1, cfg.steps - cfg.warmup))
    return cfg.min_lr + 0.5 * (cfg.lr - cfg.min_lr) * (1.0 + math.cos(math.pi * frac))


@torch.no_grad()
def heldout_scores(model: TextMotionEvaluator, data: CaptionedSet, max_frames: int,
                   repeats: int, seed: int = 0) -> dict[str, float]:
    """R-precision top-1/2/3 and MM-Dist of the real motions vs their canonical captions,
    mean over `repeats` shuffles (batches of 32, or all when fewer; a verbatim repeat of the
    own caption is not a competitor)."""
    was = model.training
    model.eval()
    feats, lengths, sent = make_batch(data, np.arange(len(data.clips)), max_frames, None)
    m = torch.cat([model.encode_motion(feats[a:a + 256], lengths[a:a + 256])
                   for a in range(0, len(feats), 256)]).numpy()
    t = model.encode_text(sent).numpy()
    model.train(was)
    rng = np.random.default_rng(seed)
    ids = [data.captions[i][0] for i in range(len(data.clips))]  # same caption, same id
    runs = [M.r_precision(m, t, batch_size=min(32, len(m)), rng=rng, text_ids=ids)
            for _ in range(repeats)]
    return {k: float(np.mean([r[k] for r in runs])) for k in runs[0]}


def train(cfg: EvalTrainConfig) -> Path:
    t_start = time.perf_counter()
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    out = Path(cfg.out)
    ckpt = Path(cfg.ckpt) if cfg.ckpt else out / "ckpt"

    from msq.text import TextEncoder

    encoder = TextEncoder(cfg.text_model)
    train_set = load_captioned(cfg.data, cfg, encoder)
    held = load_captioned(cfg.heldout, cfg, encoder) if cfg.heldout else None
    mean, std = D.feature_stats([D.MotionClip("", c, "") for c in train_set.clips])
    mcfg = EvaluatorConfig(**{**asdict(cfg.model), "text_dim": encoder.dim})
    model = TextMotionEvaluator(mcfg)
    model.set_normalization(torch.from_numpy(mean), torch.from_numpy(std))
    model.train()
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay,
                            foreach=False)
    step, spent_before = 0, 0.0
    if cfg.resume and (ckpt / "state.json").is_file():
        state = load_checkpoint(ckpt, model, opt, None)
        step, spent_before = int(state["step"]), float(state.get("elapsed_s", 0.0))
    n = len(train_set.clips)
    bs = min(cfg.batch_size, n)
    per_epoch = n // bs
    out.mkdir(parents=True, exist_ok=True)
    csv = out / "metrics.csv"
    if step == 0 or not csv.is_file():
        csv.write_text("step,lr,loss,elapsed_s,val_top1,val_top2,val_top3,val_mm_dist\n")
    print(f"msq.eval.train_evaluator: {model.num_parameters()} parameters, {n} train motions "
          f"({len(train_set.texts)} captions), {len(held.clips) if held else 0} held-out, "
          f"batch {bs}; from step {step}", flush=True)

    def elapsed() -> float:
        return spent_before + time.perf_counter() - t_start

    def save(val: dict[str, float] | None) -> None:
        save_checkpoint(ckpt, model, opt, None, step,
                        {"elapsed_s": elapsed(), "config": json.loads(json.dumps(
                            asdict(cfg), default=str))})
        extra = {"text_model": cfg.text_model, "trained": {
            "data": cfg.data, "heldout": cfg.heldout, "steps": step,
            "elapsed_s": round(elapsed(), 1), "train_motions": n, "heldout_scores": val}}
        save_evaluator(model, out, extra)

    val: dict[str, float] | None = None
    while step < cfg.steps:
        order = np.random.default_rng([cfg.seed, step // per_epoch]).permutation(n)
        b = step % per_epoch
        gen = np.random.default_rng([cfg.seed, 1_000_000 + step])
        feats, lengths, sent = make_batch(train_set, order[b * bs:(b + 1) * bs],
                                          cfg.max_frames, gen)
        lr = lr_at(cfg, step)
        for g in opt.param_groups:
            g["lr"] = lr
        loss = model(feats, lengths, sent)
        loss_value = float(loss.detach())
        opt.zero_grad(set_to_none=True)
        loss.backward()
        if cfg.grad_clip > 0:
            nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
        opt.step()
        step += 1
        budget_hit = cfg.max_minutes > 0 and elapsed() > cfg.max_minutes * 60
        last = step >= cfg.steps or budget_hit
        if step % cfg.log_every == 0 or last:
            cols = ["", "", "", ""]
            if held is not None and cfg.eval_every and (step % cfg.eval_every == 0 or last):
                val = heldout_scores(model, held, cfg.max_frames, cfg.eval_repeats)
                cols = [f"{val[k]:.4f}" for k in ("top1", "top2", "top3", "mm_dist")]
            with csv.open("a") as fh:
                fh.write(f"{step},{lr:.3e},{loss_value:.5f},{elapsed():.1f},"
                         + ",".join(cols) + "\n")
            print(f"step {step} loss {loss_value:.4f} {elapsed():.0f}s"
                  + (f" val top1 {cols[0]} top3 {cols[2]}" if cols[0] else ""), flush=True)
        if step % cfg.save_every == 0 or last:
            save(val)
        if budget_hit:
            break
    if not (out / "model.safetensors").is_file():
        save(val)
    return out


def train_config(overrides: list[str]) -> EvalTrainConfig:
    return compose("eval/evaluator", overrides, EvalTrainConfig)


def main(overrides: list[str] | None = None) -> None:
    cfg = train_config(list(sys.argv[1:] if overrides is None else overrides))
    print(f"evaluator written to {train(cfg)}")


if __name__ == "__main__":
    main()
