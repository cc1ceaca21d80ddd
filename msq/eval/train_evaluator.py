"""Train the text-motion evaluator: `python -m msq.eval.train_evaluator data=DIR heldout=DIR out=DIR
steps=N threads=1 max_minutes=15`.

config -> data (Motion NPZ folders whose `text` holds captions, one a line, the first
canonical; h3d263 at 20 fps; captions embedded once by the frozen TextEncoder) -> model -> AdamW
-> `msq.train.loop.run_loop` (warm-up + cosine lr, symmetric InfoNCE, clipping, CSV log with
the held-out R-precision, exact-resume checkpoints, Ctrl-C and budget stops). `out/` itself
holds the evaluator to ship (`model.safetensors` + `config.json` with the normalisation stats),
written only when the run completed its `steps` (before that: `out/latest/`), beside
`metrics.csv` and `curves.png`.

Each step draws its batch from the (seed, epoch) permutation of the motions and its crops and
captions from a generator seeded by (seed, step), so resume is exact: the data a step sees is a
pure function of the step. The resume checkpoint (weights, AdamW state, RNG, step) goes to
`ckpt` (default `out/ckpt`; point it elsewhere to keep the shipped folder small).
`max_minutes` counts wall time from the start of the run, data preparation included.
"""

from __future__ import annotations

import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch

from msq.config import compose
from msq.eval import metrics as M
from msq.eval.evaluator import pad_features
from msq.eval.model import EvaluatorConfig, TextMotionEvaluator
from msq.train import data as D
from msq.train import loop as L

CAPTION_TOOL = "tools/make_caption_corpus.py"  # makes the captioned folders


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
    stop_at: int = 0                  # stop (and save) after this step; 0 = steps
    resume: bool = True
    progress: bool = True             # tqdm bar (else a printed line per logged step)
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
    motions = [m for m in D.load_motion_folder(folder, cfg.data_limit, CAPTION_TOOL)
               if m.text.strip()]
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
    """Train (or resume) the evaluator; returns the exported folder (`out` when complete)."""
    t_start = time.perf_counter()
    L.check_settings(cfg)
    L.check_fields(cfg, positive=("max_frames", "eval_repeats"))
    L.check_fields(cfg.model, "model.", positive=("fps", "width", "blocks", "kernel",
                                                   "text_hidden", "embed_dim", "temperature"),
                   non_negative=("downsample_blocks", "std_floor"), fractions=("dropout",))
    for key in ("data", "heldout"):  # both folders exist before the text model is loaded
        folder = getattr(cfg, key)
        if folder and not Path(folder).is_dir():
            raise FileNotFoundError(f"motion folder not found: {folder} (make one with "
                                    f"{CAPTION_TOOL} --out FOLDER)")
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    out = Path(cfg.out)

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
    n = len(train_set.clips)
    bs = min(cfg.batch_size, n)
    per_epoch = L.batches_per_epoch(n, bs, 1, "motions")

    def batches(epoch: int, skip: int, rank: int, world: int):
        order = np.random.default_rng([cfg.seed, epoch]).permutation(n)
        for b in range(skip, per_epoch):
            gen = np.random.default_rng([cfg.seed, 1_000_000 + epoch * per_epoch + b])
            yield make_batch(train_set, order[b * bs:(b + 1) * bs], cfg.max_frames, gen)

    def evaluate() -> dict[str, float]:
        scores = heldout_scores(model, held, cfg.max_frames, cfg.eval_repeats)
        return {f"val_{k}": v for k, v in scores.items()}

    def export(folder: Path, progress: L.Progress) -> None:
        scores = {k.removeprefix("val_"): v for k, v in progress.evaluated.items()} or None
        model.save_pretrained(folder, {"text_model": cfg.text_model, "trained": {
            "data": cfg.data, "heldout": cfg.heldout, "steps": progress.step,
            "elapsed_s": round(progress.elapsed_s, 1), "train_motions": n,
            "heldout_scores": scores}})

    hooks = L.LoopHooks(
        batches=batches, per_epoch=per_epoch, loss=lambda b: {"loss": model(*b)},
        export=export, unit="motions", count=lambda b: len(b[0]),
        evaluate=evaluate if held is not None else None,
        val_columns=("val_top1", "val_top2", "val_top3", "val_mm_dist"),
        summary=f"{model.num_parameters()} parameters, {n} train motions "
                f"({len(train_set.texts)} captions), {len(held.clips) if held else 0} "
                f"held-out, batch {bs}")
    paths = L.RunPaths.under(out, ckpt=cfg.ckpt, final=out)
    return L.run_loop(cfg, "msq.eval.train_evaluator", model, opt, hooks, paths=paths,
                      clock_start=t_start).export


def train_config(overrides: list[str]) -> EvalTrainConfig:
    return compose("eval/evaluator", overrides, EvalTrainConfig)


def main(overrides: list[str] | None = None) -> None:
    cfg = train_config(list(sys.argv[1:] if overrides is None else overrides))
    print(f"evaluator written to {train(cfg)}")


if __name__ == "__main__":
    main()
