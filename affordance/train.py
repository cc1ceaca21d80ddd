"""Train the stage-1 model: `python -m affordance.train key=value ...`
(configs/train/affordance.yaml).

    config -> cached crops (`python -m hsi.synth.crops` writes them from an `hsi synth`
    dataset: jittered crops for train, centred ones for val) -> map statistics of the maps
    -> AffordanceNet -> AdamW, warm-up + cosine -> the one loop (msq.train.loop: resume,
    budget, Ctrl-C, CSV, curves) -> out/final, an `AffordancePredictor` folder

Each step: a batch of crops in a seeded order, each with one of its sentences (the dataset's
instruction or afford-motion's templated rewrite, drawn per step), MSE on the normalised map
(`affordance.model.training_loss`, with text dropout). Held-out: mean MSE over `eval_limit`
centred val crops. With `text_drop=1.0` the same trainer makes the text-blind baseline.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from affordance.data import CropSet, collate
from affordance.maps import MapStats
from affordance.model import AffordanceConfig, AffordanceNet, predict, training_loss
from affordance.predictor import AffordancePredictor
from msq.config import compose
from msq.train import loop as L


@dataclass
class TrainConfig:
    """configs/train/affordance.yaml."""

    data: str = "outputs/affordance/crops/train"   # cached crops (python -m hsi.synth.crops)
    heldout: str | None = "outputs/affordance/crops/val"
    data_limit: int | None = None
    text_model: str | None = None                     # None = MiniLM
    out: str = "outputs/affordance/run"
    steps: int = 3000
    batch_size: int = 8
    lr: float = 1e-3
    min_lr: float = 2e-5
    warmup: int = 100
    weight_decay: float = 0.01
    grad_clip: float = 1.0
    rewrite_share: float = 0.5   # share of steps a crop is shown with its templated rewrite
    seed: int = 0
    threads: int = 0
    log_every: int = 20
    eval_every: int = 250
    eval_limit: int = 128
    save_every: int = 250
    max_minutes: float = 0.0
    stop_at: int = 0
    resume: bool = True
    progress: bool = True
    model: AffordanceConfig = field(default_factory=AffordanceConfig)


def map_stats(crops: CropSet, limit: int = 512) -> MapStats:
    """Statistics of the first `limit` training maps (every point counts)."""
    return MapStats.of(np.stack([crops.crop(i).map for i in range(min(limit, len(crops)))]))


def heldout_mse(net: AffordanceNet, held: CropSet, stats: MapStats, text_model: str | None,
                limit: int, batch: int = 8) -> dict[str, float]:
    from msq.tasks.common import text_encoder

    enc = text_encoder(text_model)
    was = net.training
    net.eval()
    errs = []
    n = min(limit, len(held))
    for start in range(0, n, batch):
        crops = [held.crop(i) for i in range(start, min(n, start + batch))]
        b = collate(crops, enc, stats=stats)
        pred = predict(net, b["xyz"], b["rgb"], b["geo"], b["sentence"], b["words"],
                       b["words_mask"], b["label"])
        errs.append(((pred - b["map"]) ** 2).mean((1, 2)))
    net.train(was)
    return {"val_mse": float(torch.cat(errs).mean())}


def train(cfg: TrainConfig) -> Path:
    """Train (or resume); returns the exported folder (out/final when complete)."""
    from msq.tasks.common import text_encoder

    L.check_settings(cfg)
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    train_set = CropSet(cfg.data, cfg.data_limit)
    held = CropSet(cfg.heldout) if cfg.heldout else None
    stats = map_stats(train_set)
    enc = text_encoder(cfg.text_model)
    torch.manual_seed(cfg.seed)
    net = AffordanceNet(cfg.model).train()
    gen = torch.Generator().manual_seed(cfg.seed)
    opt = torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)

    def batches(epoch: int, skip: int, rank: int, world: int):
        rng = np.random.default_rng([cfg.seed, epoch])
        order = rng.permutation(len(train_set))[rank::world]
        picks = (rng.random(len(train_set)) < cfg.rewrite_share).astype(int)
        for k, crops in enumerate(train_set.batches(order, cfg.batch_size)):
            if k < skip:
                continue
            idx = order[k * cfg.batch_size:(k + 1) * cfg.batch_size]
            yield collate(crops, enc, [int(picks[i]) for i in idx], stats)

    def export(folder: Path, progress: L.Progress) -> None:
        meta = {"training": {"step": progress.step, "steps": cfg.steps,
                             "elapsed_s": round(progress.elapsed_s, 1),
                             "train_crops": len(train_set), "data": cfg.data,
                             **progress.evaluated}}
        AffordancePredictor(net, stats, cfg.text_model, meta).save_pretrained(folder)
        net.train()

    hooks = L.LoopHooks(
        batches=batches,
        per_epoch=L.batches_per_epoch(len(train_set), cfg.batch_size, 1, "crops"),
        loss=lambda b: training_loss(net, b, gen), export=export,
        columns=("loss", *(f"mse_{k}" for k in range(6))), unit="crops",
        count=lambda b: len(b["texts"]),
        evaluate=(lambda: heldout_mse(net, held, stats, cfg.text_model, cfg.eval_limit))
        if held else None,
        val_columns=("val_mse",), curves=("loss", "val_mse"),
        curves_label="MSE (normalised map)",
        summary=f"{net.num_parameters()} parameters, objective {cfg.model.objective}, "
                f"{len(train_set)} train crops, {len(held) if held else 0} held-out crops")
    return L.run_loop(cfg, "train-affordance", net, opt, hooks).export


def check_crops(key: str, folder: str, limit: int | None = None) -> None:
    """Entry-level check of a cached-crop folder argument (`key=folder`), before torch or a
    model is touched: it exists, is a folder, holds crop files, each an NPZ (zip) file (a text
    file named .npz would otherwise surface as numpy's "pickled (object) data" message)."""
    import zipfile

    path = Path(folder)
    if limit is not None and limit < 1:
        raise ValueError(f"limit={limit}: expected at least 1 crop (null = all)")
    if not path.exists():
        raise FileNotFoundError(f"{key}={folder}: no such folder (build cached crops with "
                                "`python -m hsi.synth.crops dataset=DIR out=DIR`)")
    if not path.is_dir():
        raise NotADirectoryError(f"{key}={folder} is a file; expected a folder of cached crops")
    files = sorted(path.glob("*.npz"))[:limit]
    if not files:
        raise FileNotFoundError(f"{key}={folder}: no cached crops (*.npz); build them with "
                                "`python -m hsi.synth.crops dataset=DIR out=DIR`")
    for f in files:
        if f.stat().st_size == 0 or not zipfile.is_zipfile(f):
            raise ValueError(f"{f}: not an NPZ (zip) file; expected a cached crop "
                             "(affordance.data.save_crop)")


def check_config(cfg: TrainConfig) -> None:
    """Every setting checkable in a moment, before the crops, the text encoder or the model
    are loaded (L.check_settings covers the loop's own: steps, batch_size, lr, out, ...)."""
    L.check_settings(cfg)
    if not 0 <= cfg.rewrite_share <= 1:
        raise ValueError(f"rewrite_share={cfg.rewrite_share}: expected a share in [0, 1]")
    if cfg.data_limit is not None and cfg.data_limit < 1:
        raise ValueError(f"data_limit={cfg.data_limit}: expected at least 1 crop (null = all)")
    if cfg.eval_limit < 1:
        raise ValueError(f"eval_limit={cfg.eval_limit}: expected at least 1 crop")
    check_crops("data", cfg.data, cfg.data_limit)
    if cfg.heldout:
        check_crops("heldout", cfg.heldout, cfg.eval_limit)


def main(argv: list[str] | None = None) -> None:
    args = list(sys.argv[1:] if argv is None else argv)
    cfg = compose("train/affordance", args, TrainConfig)
    check_config(cfg)
    print(f"affordance model written to {train(cfg)}")


if __name__ == "__main__":
    from msq.verbs import Keys, main_module

    sys.exit(main_module("python -m affordance.train", main,
                         keys=Keys(TrainConfig, "train/affordance"),
                         about="Train the stage-1 model on cached crops."))
