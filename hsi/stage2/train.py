"""Train stage 2: `python -m hsi.stage2.train key=value ...` (configs/train/stage2.yaml).

    config -> the text-to-motion bundle to start from (`init`: its tokenizer, frozen; its
    transformer and length estimator, fine-tuned) -> scene pairs (hsi.stage2.data: crops in
    the motion's start frame, ground-truth and predicted maps, token ids, captions; cached) ->
    AffordanceTokens (new) + MaskedTransformer with `scene_dim` (the bundle's weights, a new
    scene projection) -> AdamW, warm-up + cosine -> the one loop (msq.train.loop) -> out/final,
    a generator bundle with the scene encoder as its `scene` extra.

Each step: a batch of (crop, caption) pairs in a seeded order; each sample's map is stage 1's
prediction with probability `predicted_share`, else the ground truth (afford-motion trains on
ground truth and tests on predictions; a share of predictions teaches the model their errors).
Condition dropout per condition: the text with `text_drop`, the scene with `scene_drop`, both
with the transformer's `cond_drop` (so guidance can use text-only and scene-only predictions).
Held-out: masked-token loss and accuracy with the scene, and without it (the scene's share of
what the model knows).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import torch
from torch import nn

from affordance.tokens import AffordanceTokens, TokensConfig
from hsi.stage2.data import SceneBatch, ScenePairs, scene_pairs
from msq.config import compose
from msq.length import LengthEstimator
from msq.masking import mask_tokens
from msq.train import loop as L
from msq.train.tokens import tokenizer_digest
from msq.train.train_transformer import MaskRNG
from msq.transformer import MaskedTransformer, training_loss
from msq.transformer_io import Generator, load_generator, save_generator

TASK = "hsi"


@dataclass
class TrainConfig:
    """configs/train/stage2.yaml."""

    init: str = "checkpoints/msq-t2m"                 # text-to-motion bundle to start from
    dataset: str = "outputs/synth200"                 # the dataset the crops were built from
    format: str = "auto"
    data: str = "outputs/stage2/crops/train"          # cached crops (python -m hsi.synth.crops)
    heldout: str | None = "outputs/stage2/crops/val"
    affordance: str | None = "checkpoints/affordance"  # stage 1 for the predicted maps
    predicted_share: float = 0.25
    text_drop: float = 0.1
    scene_drop: float = 0.1
    data_limit: int | None = None
    out: str = "outputs/stage2/run"
    steps: int = 3000
    batch_size: int = 16
    lr: float = 2e-4
    min_lr: float = 1e-5
    warmup: int = 100
    weight_decay: float = 0.01
    grad_clip: float = 1.0
    length_weight: float = 0.1
    seed: int = 0
    threads: int = 0
    log_every: int = 20
    eval_every: int = 250
    eval_limit: int = 256
    save_every: int = 250
    max_minutes: float = 0.0
    stop_at: int = 0
    resume: bool = True
    progress: bool = True
    tokens: TokensConfig = field(default_factory=TokensConfig)


class SceneNet(nn.Module):
    """What is trained: the scene encoder, the transformer, the length estimator."""

    def __init__(self, scene: AffordanceTokens, transformer: MaskedTransformer,
                 length: LengthEstimator) -> None:
        super().__init__()
        self.scene, self.transformer, self.length = scene, transformer, length

    def condition(self, b: SceneBatch, keep_text: torch.Tensor | None = None,
                  keep_scene: torch.Tensor | None = None):
        tokens = self.scene(b.xyz, b.rgb, b.amap, b.geo)
        mask = torch.ones(tokens.shape[:2], dtype=torch.bool, device=tokens.device)
        if keep_scene is not None:
            mask = mask & keep_scene[:, None].to(mask.device)
        return replace(b.tokens.cond, scene=tokens, scene_mask=mask, text_mask=keep_text)

    def forward(self, b: SceneBatch, gen: torch.Generator, cfg: TrainConfig
                ) -> dict[str, torch.Tensor]:
        n = len(b)
        keep_text = torch.rand(n, generator=gen) >= cfg.text_drop
        keep_scene = torch.rand(n, generator=gen) >= cfg.scene_drop
        cond = self.condition(b, keep_text, keep_scene)
        tok, _ = training_loss(self.transformer, b.tokens.ids, cond, gen)
        ln = self.length.loss(cond.text, b.tokens.frames)
        return {"loss": tok + cfg.length_weight * ln, "token_loss": tok.detach(),
                "length_loss": ln.detach()}


@torch.no_grad()
def heldout_metrics(net: SceneNet, held: ScenePairs, limit: int, seed: int = 1234
                    ) -> dict[str, float]:
    """Masked-token loss / accuracy on the first `limit` held-out pairs (ground-truth maps,
    fixed masks), with the scene and with the scene dropped."""
    was = net.training
    net.eval()
    out = {}
    for name, scene in (("", True), ("_noscene", False)):
        gen = torch.Generator().manual_seed(seed)
        total = hits = count = 0.0
        idx = list(range(min(limit, len(held))))
        for a in range(0, len(idx), 32):
            b = held.batch(idx[a:a + 32])
            keep = torch.full((len(b),), scene)
            cond = net.condition(b, keep_scene=keep)
            masked = mask_tokens(b.tokens.ids, net.transformer.codebook_sizes, gen)
            logits = net.transformer(masked.inputs, cond)
            for lg, tg, m in zip(logits, b.tokens.ids, masked.loss_mask, strict=True):
                if m.any():
                    total += float(nn.functional.cross_entropy(lg[m], tg[m], reduction="sum"))
                    hits += float((lg[m].argmax(-1) == tg[m]).sum())
                    count += int(m.sum())
        out[f"val_loss{name}"] = total / max(count, 1)
        out[f"val_acc{name}"] = hits / max(count, 1)
    net.train(was)
    return out


def tokenizer_id(tok) -> dict:
    """What a stage-2 bundle records of the tokenizer it was trained on (checked at load)."""
    return {"representation": tok.config.representation, "fps": float(tok.fps),
            "digest": tokenizer_digest(tok)}


def build_net(base: Generator, tokens: TokensConfig) -> SceneNet:
    """The bundle's transformer widened with a scene input (its weights kept; the scene
    projection new), its length estimator, a new scene encoder."""
    tcfg = replace(base.transformer.config, scene_dim=tokens.dim)
    transformer = MaskedTransformer(tcfg)
    missing, unexpected = transformer.load_state_dict(base.transformer.state_dict(), strict=False)
    if unexpected or any(not k.startswith("scene_proj.") for k in missing):
        raise ValueError(f"init bundle does not fit: missing {missing}, unexpected {unexpected}")
    return SceneNet(AffordanceTokens(tokens), transformer, base.length)


def check_config(cfg: TrainConfig) -> None:
    """Settings checkable before anything is loaded."""
    from affordance.train import check_crops

    L.check_settings(cfg)
    for key in ("predicted_share", "text_drop", "scene_drop"):
        if not 0 <= getattr(cfg, key) <= 1:
            raise ValueError(f"{key}={getattr(cfg, key)}: expected a share in [0, 1]")
    if cfg.eval_limit < 1:
        raise ValueError(f"eval_limit={cfg.eval_limit}: expected at least 1 pair")
    if not (Path(cfg.init) / "config.json").is_file():
        raise FileNotFoundError(f"init={cfg.init}: no generator bundle there (a text-to-motion "
                                "bundle from msq train-transformer, e.g. checkpoints/msq-t2m)")
    if not Path(cfg.dataset).is_dir():
        raise FileNotFoundError(f"dataset={cfg.dataset}: no such folder (the dataset the crops "
                                "were built from: hsi synth out=DIR)")
    check_crops("data", cfg.data, cfg.data_limit)
    if cfg.heldout:
        check_crops("heldout", cfg.heldout)
    if cfg.predicted_share > 0 and not cfg.affordance:
        raise ValueError("predicted_share > 0 needs affordance=DIR (the stage-1 model)")


def train(cfg: TrainConfig) -> Path:
    """Train (or resume); returns the exported bundle (out/final when complete)."""
    check_config(cfg)
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    base = load_generator(cfg.init)
    tok = base.tokenizer
    predictor = None
    if cfg.affordance and cfg.predicted_share > 0:
        from affordance.predictor import AffordancePredictor

        predictor = AffordancePredictor.from_pretrained(cfg.affordance)
    cache = Path(cfg.out) / "cache"

    def pairs(folder: str, limit: int | None) -> ScenePairs:
        return scene_pairs(folder, cfg.dataset, tok, cache, predictor, str(cfg.affordance),
                           fmt=cfg.format, text_model=base.text_model,
                           words=base.transformer.config.text_words, limit=limit)

    train_set = pairs(cfg.data, cfg.data_limit)
    held = pairs(cfg.heldout, None) if cfg.heldout else None
    torch.manual_seed(cfg.seed)
    net = build_net(base, cfg.tokens).train()
    gen = torch.Generator().manual_seed(cfg.seed)
    opt = torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay,
                            foreach=False)

    def batches(epoch: int, skip: int, rank: int, world: int):
        rng = np.random.default_rng([cfg.seed, epoch])
        order = rng.permutation(len(train_set))[rank::world]
        use_pred = rng.random(len(train_set)) < cfg.predicted_share
        for k in range(skip, len(order) // cfg.batch_size):
            idx = order[k * cfg.batch_size:(k + 1) * cfg.batch_size]
            yield train_set.batch(idx, use_pred[idx])

    def export(folder: Path, progress: L.Progress) -> None:
        meta = {"task": TASK, "fps": tok.fps, "max_frames": int(base.meta.get("max_frames", 196)),
                "frame": "start", "scene_points": int(train_set.arrays["xyz"].shape[1]),
                "tokenizer": tokenizer_id(tok),
                "training": {"step": progress.step, "steps": cfg.steps, "init": cfg.init,
                             "elapsed_s": round(progress.elapsed_s, 1),
                             "train_pairs": len(train_set), "data": cfg.data,
                             "predicted_share": cfg.predicted_share, "text_drop": cfg.text_drop,
                             "scene_drop": cfg.scene_drop, **progress.evaluated}}
        save_generator(folder, Generator(net.transformer, tok, net.length, base.text_model, meta,
                                         {"scene": net.scene}))
        net.train()

    hooks = L.LoopHooks(
        batches=batches,
        per_epoch=L.batches_per_epoch(len(train_set), cfg.batch_size, 1, "pairs"),
        loss=lambda b: net(b, gen, cfg), export=export,
        save_extra=MaskRNG(gen).save, load_extra=MaskRNG(gen).load,
        columns=("loss", "token_loss", "length_loss"), unit="pairs", count=len,
        evaluate=(lambda: heldout_metrics(net, held, cfg.eval_limit)) if held else None,
        val_columns=("val_loss", "val_acc", "val_loss_noscene", "val_acc_noscene"),
        curves=("token_loss", "val_loss", "val_loss_noscene"),
        curves_label="masked-token cross-entropy",
        summary=f"{sum(p.numel() for p in net.parameters())} parameters, "
                f"{len(train_set)} train pairs ({train_set.num_clips} crops), "
                f"{len(held) if held else 0} held-out pairs, predicted maps "
                f"{cfg.predicted_share:g}")
    return L.run_loop(cfg, "train-stage2", net, opt, hooks).export


def main(argv: list[str] | None = None) -> None:
    cfg = compose("train/stage2", list(sys.argv[1:] if argv is None else argv), TrainConfig)
    print(f"stage-2 bundle written to {train(cfg)}")


if __name__ == "__main__":
    from msq.verbs import Keys, main_module

    sys.exit(main_module("python -m hsi.stage2.train", main,
                         keys=Keys(TrainConfig, "train/stage2"),
                         about="Train stage 2 (text + affordance tokens) from a text-to-motion "
                               "bundle."))
