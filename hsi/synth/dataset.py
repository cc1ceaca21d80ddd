"""`hsi synth`: the HUMANISE-style data engine, scenes -> motions -> alignment -> text -> samples.

Per scene (one task, `synth_scene`): a procedural room (`scenes.procedural.generate_scene`), its
alignment context (`hsi.synth.align.prepare_scene`), then the samples of `hsi.synth.sampler`
(`sample_scene`: attempts until `per_scene` samples are accepted or `per_scene * attempts`
attempts are spent; each draws an action, a target, a body and a motion, checks, places and
words it), written here as each is accepted.

Determinism: every draw of an attempt comes from `sample_rng(seed, scene, attempt)` (a numpy
SeedSequence, platform independent), rooms from `scene_seed(seed, scene)`, and a scene is one
task run start to end by one process, so no byte depends on the worker count or the scheduling.
Files get fixed bytes: motion NPZs through `save_npz` (zip entries with a fixed time stamp,
stored, so no zlib build changes a byte), JSON with sorted keys, CSV rows in (scene, sample)
order. (Across machines this holds as long as numpy's float results agree: same versions and
CPU features; a last-bit difference can flip a threshold.)

Layout under `out` (HUMANISE's 2023 re-format; `hsi.synth.humanise` has the columns):
`annotation.csv`; `motions/<motion_id>.npz` (Motion NPZ: joints (T, 22, 3) at 30 fps in the
scene frame, fps, text, meta, plus `transform` (4, 4), the placement of the synthesised clip);
`scenes/<scene_id>/` ScanNet files (`write_scannet`) and `<scene_id>.meta.json` (room and object
records, so readers get the layout supports back); `splits/{train,val,test}.txt` (scene ids,
80/10/10 by scene in blocks of ten indices, seeded: no scene in two splits, and growing
`n_scenes` moves none); `shards/<scene_id>.json` (a scene's rows and rejection counts, written
last); `manifest.json` (the generating settings and completed scenes, rewritten atomically after
each scene; a rerun skips those and redoes any other); `stats.json`.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import shutil
import sys
import zipfile
from collections import Counter
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from hsi.synth.config import ACTIONS, SynthConfig, SynthError, synth_config
from hsi.synth.sampler import sample_rng, sample_scene
from msq_hsi.atomic import atomic_path, writable_dir, write_atomic

FORMAT = "msq-hsi-synth/1"
_ZIP_TIME = (1980, 1, 1, 0, 0, 0)


class SynthInterrupted(RuntimeError):
    """`stop_after` reached: the run stopped on purpose (tests simulate a crash with it)."""


# -- seeds and splits -------------------------------------------------------------------------
def scene_seed(seed: int, index: int, attempt: int = 0) -> int:
    """The `generate_scene` seed of scene `index` (a SeedSequence, platform independent)."""
    return int(np.random.SeedSequence([seed, index, attempt, 1]).generate_state(1, np.uint32)[0])


def split_of(seed: int, index: int, split: Sequence[float] = (0.8, 0.1, 0.1)) -> str:
    """"train", "val" or "test" for scene `index`: each block of ten consecutive indices gets
    exactly the split's tenths, in a seeded order."""
    counts = [round(r * 10) for r in split]
    rank = int(np.random.default_rng([seed, index // 10, 3]).permutation(10)[index % 10])
    return "train" if rank < counts[0] else "val" if rank < counts[0] + counts[1] else "test"


def scene_id_of(index: int) -> str:
    return f"synth{index:05d}_00"


def motion_id_of(index: int, sample: int) -> str:
    return f"{index:05d}_{sample:03d}"


# -- deterministic files ----------------------------------------------------------------------
def save_npz(path: str | os.PathLike, arrays: dict[str, Any], compress: bool = False) -> Path:
    """An NPZ (readable by `np.load(allow_pickle=False)`) whose bytes depend only on `arrays`:
    np.savez stamps each zip entry with the current time, this writes a fixed one."""
    path = Path(path)
    mode = zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED
    with atomic_path(path) as tmp, zipfile.ZipFile(tmp, "w", mode) as zf:
        for name, value in arrays.items():
            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.asanyarray(value), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=_ZIP_TIME)
            info.compress_type, info.external_attr = mode, 0o644 << 16
            zf.writestr(info, buf.getvalue())
    return path


def _json(data: Any) -> str:
    return json.dumps(data, indent=1, sort_keys=True) + "\n"


def file_hashes(root: str | os.PathLike) -> dict[str, str]:
    """sha256 of every file under `root` by relative path (the determinism tests compare them)."""
    root = Path(root)
    return {p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


# -- one scene (the unit of work, of resume and of the split) ---------------------------------
def _make_scene(cfg: SynthConfig, index: int) -> tuple[Any, int]:
    from scenes.procedural import generate_scene, room_config

    room = room_config(cfg.generator)
    for attempt in range(5):
        seed = scene_seed(cfg.seed, index, attempt)
        try:
            return generate_scene(seed, room), seed
        except RuntimeError:  # a room the generator could not furnish: a new deterministic one
            continue
    raise SynthError(f"scene {index}: the generator failed five seeds")


def synth_scene(cfg: SynthConfig, index: int, root: str | os.PathLike) -> dict[str, Any]:
    """Generate scene `index` and its samples under `root`; returns its shard (rows, counts),
    also written to `shards/<scene_id>.json` last, so a shard on disk means a finished scene."""
    from hsi.synth.align import prepare_scene

    root = Path(root)
    sid = scene_id_of(index)
    for stale in (root / "motions").glob(f"{index:05d}_*.npz"):  # an interrupted earlier try
        stale.unlink()
    scene, seed = _make_scene(cfg, index)
    scene.name = sid
    align_cfg = _align_config(cfg)
    ctx = prepare_scene(scene, align_cfg)
    rows, reasons, per_action, used = sample_scene(
        cfg, index, ctx, align_cfg, [ACTIONS[a] for a in cfg.actions],
        lambda k, placement, words: _write_sample(root, cfg, index, k, scene, placement, words))
    if cfg.write_scenes:
        _write_scene(root, scene, sid, seed)
    shard = {"scene_id": sid, "index": index, "seed": seed, "split": split_of(
        cfg.seed, index, cfg.split), "rows": rows, "attempts": used,
        "accepted": dict(sorted(per_action.items())),
        "rejections": dict(sorted(reasons.items()))}
    write_atomic(root / "shards" / f"{sid}.json", _json(shard))
    return shard


def _align_config(cfg: SynthConfig) -> Any:
    """configs/synth/align.yaml with the `align` overrides (SynthError on unknown keys)."""
    from hsi.synth.config import AlignConfig

    try:
        return AlignConfig.load({**asdict(AlignConfig.load("align")), **cfg.align})
    except (KeyError, TypeError, ValueError) as err:
        raise SynthError(f"align: {err.args[0] if err.args else err}") from None


def _room_config(cfg: SynthConfig) -> Any:
    """The scene generator's settings (`generator=`), checked before anything is written."""
    from scenes.procedural import room_config

    try:
        return room_config(cfg.generator)
    except (KeyError, TypeError, ValueError) as err:
        raise SynthError(f"generator: {err.args[0] if err.args else err}") from None


def _write_sample(root: Path, cfg: SynthConfig, index: int, k: int, scene: Any, placement: Any,
                  words: Any) -> dict[str, Any]:
    mid = motion_id_of(index, k)
    inst = scene.instance(placement.target_id)
    motion = placement.motion
    meta = dict(motion.meta, sample={
        "motion_id": mid, "scene_id": scene.name, "action": placement.action,
        "object_id": inst.id, "object_label": inst.label, "placement": placement.to_dict(),
        "reference": asdict(words.reference)})
    save_npz(root / "motions" / f"{mid}.npz", {
        "joints": motion.joints.astype(np.float32), "fps": np.float64(motion.fps),
        "text": np.str_(words.text), "meta": np.str_(json.dumps(meta, sort_keys=True)),
        "transform": np.asarray(placement.transform, np.float64)}, cfg.compress)
    return {"motion_id": mid, "scene_id": scene.name, "scene_trans": [0.0, 0.0, 0.0],
            "object_id": inst.id, "object_label": inst.label,
            "object_semantic_label": inst.nyu40, "action": placement.action, "text": words.text}


def _write_scene(root: Path, scene: Any, sid: str, seed: int) -> None:
    from scenes.scannet import write_scannet

    folder = root / "scenes" / sid
    write_scannet(scene, folder, sid)
    write_atomic(folder / f"{sid}.meta.json", _json({**scene.meta, "generator_seed": seed}))


# -- the whole run ----------------------------------------------------------------------------
def _worker(args: tuple[SynthConfig, int, str]) -> dict[str, Any]:
    return synth_scene(*args)


def _init_worker() -> None:
    try:  # one BLAS thread per worker process: the workers are the parallelism
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
    except ImportError:
        pass


def _manifest(root: Path, cfg: SynthConfig) -> dict[str, Any]:
    """The folder's manifest (new when there is none, or with `overwrite`, which also removes
    the old dataset's files); SynthError when it was made with other settings."""
    path = root / "manifest.json"
    fresh = {"format": FORMAT, "config": cfg.generation(), "completed": {}}
    if not path.exists():
        return fresh
    if cfg.overwrite:
        for name in ("motions", "scenes", "shards", "splits"):
            shutil.rmtree(root / name, ignore_errors=True)
        for name in ("annotation.csv", "stats.json"):
            (root / name).unlink(missing_ok=True)
        return fresh
    try:
        old = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise SynthError(f"{path}: not a readable manifest ({err}); pass overwrite=true to "
                         "start the dataset afresh or pick another out=") from None
    if not isinstance(old, dict) or not isinstance(old.get("completed", {}), dict):
        raise SynthError(f"{path}: not a manifest of `hsi synth` (expected a JSON object with "
                         "\"format\", \"config\" and \"completed\"); pass overwrite=true to start "
                         "afresh or pick another out=")
    if old.get("format") != FORMAT or old.get("config") != fresh["config"]:
        diff = sorted(k for k in fresh["config"] if old.get("config", {}).get(k)
                      != fresh["config"][k])
        raise SynthError(f"{root} holds a dataset made with other settings ({diff}); pass "
                         f"overwrite=true to replace it or pick another out=")
    return old


def generate(cfg: SynthConfig) -> dict[str, Any]:
    """Run (or resume) the whole dataset; returns the summary also written to `stats.json`."""
    from tqdm import tqdm

    root = Path(cfg.out)
    _align_config(cfg)  # bad align keys fail here, not in every worker
    _room_config(cfg)   # and bad scene generator settings
    writable_dir(root)  # a file in the way or a read-only folder: one clear error
    manifest = _manifest(root, cfg)
    done = manifest["completed"]
    todo = [i for i in range(cfg.n_scenes) if scene_id_of(i) not in done
            or not (root / "shards" / f"{scene_id_of(i)}.json").exists()]
    write_atomic(root / "manifest.json", _json(manifest))
    bar = tqdm(total=cfg.n_scenes, initial=cfg.n_scenes - len(todo), unit="scene",
               disable=not cfg.progress, desc="hsi synth")
    finished = 0
    pool = None
    try:
        if cfg.workers > 1 and len(todo) > 1:
            import multiprocessing as mp

            pool = mp.get_context("spawn").Pool(min(cfg.workers, len(todo)), _init_worker)
            results = pool.imap_unordered(_worker, [(cfg, i, str(root)) for i in todo])
        else:
            results = (synth_scene(cfg, i, root) for i in todo)
        for shard in results:
            done[shard["scene_id"]] = len(shard["rows"])
            manifest["completed"] = dict(sorted(done.items()))
            write_atomic(root / "manifest.json", _json(manifest))
            finished += 1
            bar.update(1)
            bar.set_postfix(samples=sum(done.values()))
            if cfg.stop_after is not None and finished >= cfg.stop_after and finished < len(todo):
                raise SynthInterrupted(f"stopped after {finished} scene(s) (stop_after)")
        if pool is not None:
            pool.close()  # all done: let the workers exit (their CPU time is then accounted)
    finally:
        bar.close()
        if pool is not None:
            pool.terminate()
            pool.join()
    return _finish(root, cfg)


def _finish(root: Path, cfg: SynthConfig) -> dict[str, Any]:
    """annotation.csv, splits/ and stats.json from the shards of scenes 0 .. n_scenes - 1."""
    from hsi.synth.humanise import Annotation, write_annotations

    rows, splits, accepted, rejections = [], {"train": [], "val": [], "test": []}, Counter(), \
        Counter()
    for i in range(cfg.n_scenes):
        shard = json.loads((root / "shards" / f"{scene_id_of(i)}.json").read_text())
        rows += [Annotation.from_row(r) for r in shard["rows"]]
        splits[shard["split"]].append(shard["scene_id"])
        accepted.update(shard["accepted"])
        rejections.update(shard["rejections"])
    write_annotations(root / "annotation.csv", rows)
    for name, ids in splits.items():
        write_atomic(root / "splits" / f"{name}.txt", "".join(f"{s}\n" for s in ids))
    stats = {"samples": len(rows), "scenes": cfg.n_scenes, "accepted": dict(sorted(
        accepted.items())), "rejections": dict(sorted(rejections.items())),
        "split_scenes": {k: len(v) for k, v in splits.items()}}
    write_atomic(root / "stats.json", _json(stats))
    return stats


def small_dataset(out: str | os.PathLike, seed: int = 0, **overrides: Any) -> Path:
    """The ready small set of configs/synth/small.yaml (200 samples, ~25 CPU-seconds) at
    `out`; `overrides` replace its fields (e.g. `workers=1`). Returns `out`."""
    cfg = synth_config(["preset=small", f"seed={seed}", f"out={out}", "progress=false"])
    cfg = SynthConfig(**{**asdict(cfg), **overrides})
    generate(cfg)
    return Path(out)


def main(overrides: list[str]) -> dict[str, Any]:
    """`hsi synth [preset=small] n_scenes=.. per_scene=.. out=.. [actions=[..]] [workers=..]
    [seed=..]`."""
    cfg = synth_config(overrides)
    stats = generate(cfg)
    print(f"hsi synth: {stats['samples']} samples in {stats['scenes']} scenes "
          f"({stats['accepted']}) -> {cfg.out}", file=sys.stderr)
    return stats


__all__ = ["SynthConfig", "SynthError", "SynthInterrupted", "file_hashes", "generate", "main",
           "motion_id_of", "sample_rng", "save_npz", "scene_id_of", "scene_seed", "small_dataset",
           "split_of", "synth_config", "synth_scene"]
