"""Stage-1 training crops from a dataset on disk: `hsi synth`'s synthetic set, afford-motion's
preprocessed HUMANISE or the HUMANISE release (the readers of `hsi.synth.humanise`; the real
ones need `scannet=`, the release also `smplx=` and `allow_pickle=true`):

    python -m hsi.synth.crops dataset=outputs/synth300 out=outputs/affordance/crops

writes `out/train` (`train_crops` jittered crops per sample), `out/val` (synthetic sets only)
and `out/test` (one centred crop each), one `affordance.data.save_crop` file per crop named
`<motion_id>_<k>.npz`.
Resumable (a crop whose file exists is skipped), parallel over `workers` processes (each loads
the scenes of its samples once: samples come in dataset order).
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from affordance.data import make_crop, rewrite, save_crop


@dataclass
class CropsConfig:
    """configs/synth/crops.yaml."""

    dataset: str = "outputs/synth300"
    format: str = "auto"
    scannet: str | None = None
    smplx: str | None = None
    allow_pickle: bool = False
    out: str = "outputs/affordance/crops"
    train_crops: int = 2
    workers: int = 2
    limit: int | None = None
    progress: bool = True


Source = tuple[str, str, str | None, str | None, bool]   # (root, format, scannet, smplx, pickle)


def _crop_job(args: tuple[Source, str, int, int, bool, str]) -> str:
    source, split, index, k, jitter, out = args

    dataset = _dataset(source, split)
    sample = dataset[index]
    path = Path(out) / f"{sample.annotation.motion_id}_{k}.npz"
    if path.is_file():
        return path.name
    texts = [sample.text, rewrite(sample.action, sample.target_label)]
    crop = make_crop(sample.scene, sample.motion.joints, sample.target_id, sample.action, texts,
                     jitter=jitter, seed=index * 10 + k, key=sample.annotation.motion_id)
    save_crop(crop, path)
    return path.name


def _dataset(source: Source, split: str) -> Any:
    from hsi.synth.humanise import shared_dataset

    root, fmt, scannet, smplx, pickle = source
    return shared_dataset(root, fmt, split, scannet=scannet, smplx=smplx, allow_pickle=pickle,
                          key="dataset")


def build_cache(root: str | os.PathLike | Source, split: str, out: str | os.PathLike, *,
                crops: int = 1, jitter: bool = False, workers: int = 2,
                limit: int | None = None, progress: bool = True) -> Path:
    """Crops of every sample of `split` of the dataset at `root` (a folder: its format found
    from its files; or a `Source` tuple) into `out` (`crops` per sample, jittered or centred);
    returns `out`. Samples are taken in dataset order (scenes are loaded once per worker)."""
    from tqdm import tqdm

    source: Source = tuple(root) if isinstance(root, tuple) else (  # type: ignore[assignment]
        str(root), "auto", None, None, False)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    n = len(_dataset(source, split))
    n = n if limit is None else min(n, int(limit))
    jobs = [(source, split, i, k, jitter, str(out)) for i in range(n) for k in range(crops)]
    if workers > 1:
        import multiprocessing as mp

        chunk = max(1, len(jobs) // (workers * 8))
        with mp.get_context("fork").Pool(workers) as pool:
            for _ in tqdm(pool.imap(_crop_job, jobs, chunksize=chunk), total=len(jobs),
                          disable=not progress, desc=f"crops {split}"):
                pass
    else:
        for job in tqdm(jobs, disable=not progress, desc=f"crops {split}"):
            _crop_job(job)
    return out


def main(argv: list[str] | None = None) -> None:
    from msq.config import compose
    from msq_hsi.atomic import check_folder

    cfg = compose("synth/crops", list(sys.argv[1:] if argv is None else argv), CropsConfig)
    root = Path(cfg.dataset)
    if cfg.train_crops < 1 or cfg.workers < 1:
        raise ValueError(f"train_crops={cfg.train_crops}, workers={cfg.workers}: expected >= 1")
    if cfg.limit is not None and cfg.limit < 1:  # 0 would write three empty folders
        raise ValueError(f"limit={cfg.limit}: expected at least 1 sample per split "
                         "(null = all)")
    if not root.is_dir():
        raise FileNotFoundError(f"dataset={cfg.dataset}: " + (
            "is a file; expected a dataset folder" if root.exists() else
            "no such folder (make one with `hsi synth out=DIR`)"))
    check_folder(cfg.out)  # a file in the way: said before any crop, nothing created
    from hsi.synth.humanise import detect_format

    fmt = detect_format(root, "dataset") if cfg.format == "auto" else cfg.format
    source: Source = (str(root), fmt, cfg.scannet, cfg.smplx, cfg.allow_pickle)
    held = ("val", "test") if fmt == "synth" else ("test",)   # the real sets have no val split
    for split in ("train", *held):  # a folder that is no dataset: said before any mkdir
        _dataset(source, split)
    build_cache(source, "train", Path(cfg.out) / "train", crops=cfg.train_crops, jitter=True,
                workers=cfg.workers, limit=cfg.limit, progress=cfg.progress)
    for split in held:
        build_cache(source, split, Path(cfg.out) / split, crops=1, jitter=False,
                    workers=cfg.workers, limit=cfg.limit, progress=cfg.progress)


if __name__ == "__main__":
    from msq.verbs import Keys, main_module

    sys.exit(main_module("python -m hsi.synth.crops", main,
                         keys=Keys(CropsConfig, "synth/crops"),
                         about="Cache stage-1 / stage-2 training crops from a dataset."))
