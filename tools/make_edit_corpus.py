"""Write a MotionFix-style edit corpus: one NPZ per (source motion, target motion, edit text).

    python tools/make_edit_corpus.py --out outputs/edits/train --seeds 0:1500
    python tools/make_edit_corpus.py --out outputs/edits/heldout --seeds 100000:100200

Each seed draws a body, an action (walk, sit down, stand up, lie down; `ACTION_P`) and that
action's recipe from `hsi.synth.edits` (a walk along a straight or bent path, a chair or a bed
from `tools/make_motion_corpus._support`), then `random_triplet`: one applicable edit, the
source synthesized from the parameters and the target from the edited ones with the same seed,
so the pair differs only by the edit. Both motions are cut to their first `max_s` seconds
(the same frames of each). Keys: `source_joints` `(T1, 22, 3)` and `target_joints`
`(T2, 22, 3)` float32 (z-up metres, 30 fps), `fps`, `text` (the edit's wordings, the canonical
one first, "\\n"-separated) and `meta` (JSON: edit key, action, seed, the parameters the edit
changed with their old and new values). Files are written atomically and never unpickle; a
rerun skips the seeds whose file exists.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from make_motion_corpus import parse_seeds  # noqa: E402

from hsi.synth import edits as E  # noqa: E402
from hsi.synth.parametric_body import BodyShape  # noqa: E402
from hsi.synth.supports import free_support  # noqa: E402
from msq_hsi.atomic import atomic_path, write_atomic  # noqa: E402

HELDOUT_START = 100000
ACTIONS = ("walk", "sit", "stand up", "lie")
ACTION_P = (0.55, 0.2, 0.15, 0.1)  # walks have most edit kinds
KEYS = ("source_joints", "target_joints", "fps", "text", "meta")


@dataclass(frozen=True)
class EditCorpusConfig:
    max_s: float = 9.8          # longest clip, seconds (the transformer's 196 frames at 20 fps)
    walk_min_m: float = 2.5     # walk path length range, metres
    walk_max_m: float = 6.0
    bend_p: float = 0.4         # share of walks whose path has a bend
    fps: float = 30.0           # the synthesis rate (hsi.synth.walk.FPS)


def walk_path(rng: np.random.Generator, cfg: EditCorpusConfig) -> np.ndarray:
    """`(N, 2)` a straight path, or one with a bend of 30-100 degrees somewhere along it."""
    length = rng.uniform(cfg.walk_min_m, cfg.walk_max_m)
    yaw = rng.uniform(-math.pi, math.pi)
    d0 = np.array([math.cos(yaw), math.sin(yaw)])
    if rng.uniform() >= cfg.bend_p:
        return np.stack([np.zeros(2), length * d0])
    cut = rng.uniform(0.35, 0.65) * length
    yaw2 = yaw + rng.choice([-1, 1]) * math.radians(rng.uniform(30, 100))
    d1 = np.array([math.cos(yaw2), math.sin(yaw2)])
    return np.stack([np.zeros(2), cut * d0, cut * d0 + (length - cut) * d1])


def seed_triplet(seed: int, cfg: EditCorpusConfig) -> tuple[E.EditTriplet, str]:
    """(triplet, action) of one seed; deterministic in `seed`."""
    rng = np.random.default_rng(seed)
    shape = BodyShape.sample(rng)
    action = str(rng.choice(ACTIONS, p=ACTION_P))
    if action == "walk":
        synth, params = E.walk_recipe(walk_path(rng, cfg), shape, rng)
    elif action == "lie":
        synth, params = E.lie_recipe(free_support(rng, np.zeros(2), "lie"), shape, rng)
    else:
        synth, params = E.sit_recipe(free_support(rng, np.zeros(2), "sit"), shape, rng, action)
    return E.random_triplet(synth, params, action, rng), action


def changed_params(tri: E.EditTriplet) -> dict[str, list[float]]:
    """{name: [old, new]} of the parameters the edit changed."""
    edit = E.EDITS[tri.edit]
    return {c.name: [float(tri.source_params[c.name]), float(tri.target_params[c.name])]
            for c in edit.changes}


def triplet_arrays(seed: int, cfg: EditCorpusConfig) -> dict[str, np.ndarray]:
    """The NPZ contents of one seed's triplet (module docstring)."""
    tri, action = seed_triplet(seed, cfg)
    for m, which in ((tri.source, "source"), (tri.target, "target")):
        if abs(m.fps - cfg.fps) > 1e-9:
            raise ValueError(f"seed {seed}: {which} motion at {m.fps} fps, expected {cfg.fps}")
    keep = int(math.floor(cfg.max_s * cfg.fps + 1e-6))  # frames of at most max_s seconds
    edit = E.EDITS[tri.edit]
    meta = {"generator": "tools/make_edit_corpus.py", "seed": int(seed), "edit": tri.edit,
            "action": action, "edit_action": edit.action, "opposite": edit.opposite,
            "drawn_text": tri.text, "changes": changed_params(tri),
            "source_frames": tri.source.num_frames, "target_frames": tri.target.num_frames,
            "cropped_to": keep if max(tri.source.num_frames, tri.target.num_frames) > keep
            else None}
    return {"source_joints": tri.source.joints[:keep].astype(np.float32),
            "target_joints": tri.target.joints[:keep].astype(np.float32),
            "fps": np.float64(cfg.fps), "text": np.str_("\n".join(edit.texts)),
            "meta": np.str_(json.dumps(meta))}


def save_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez_compressed(fh, **arrays)


def load_triplet(path: str | Path) -> dict:
    """A triplet file as {key: array} with `meta` parsed; KeyError naming missing keys."""
    with np.load(path, allow_pickle=False) as d:
        missing = [k for k in KEYS if k not in d.files]
        if missing:
            raise KeyError(f"{path}: missing key(s) {missing}; an edit triplet has {list(KEYS)}")
        out = {k: d[k] for k in KEYS}
    out["fps"], out["text"] = float(out["fps"]), str(out["text"])
    out["meta"] = json.loads(str(out["meta"]))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", required=True, help="folder for triplet_XXXXXX.npz files")
    ap.add_argument("--seeds", default="0:1500", help="seed range A:B (B exclusive)")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)
    seeds = parse_seeds(args.seeds)
    if seeds.start < HELDOUT_START < seeds.stop:
        ap.error(f"--seeds {args.seeds} straddles the held-out start {HELDOUT_START}")
    cfg = EditCorpusConfig()
    folder = Path(args.out)
    folder.mkdir(parents=True, exist_ok=True)
    from tqdm import tqdm

    written, t0 = 0, time.perf_counter()
    for seed in tqdm(seeds, unit="triplet", disable=args.quiet, dynamic_ncols=True):
        path = folder / f"triplet_{seed:06d}.npz"
        if path.exists():  # resumable: a rerun only fills the gaps
            continue
        save_npz(path, triplet_arrays(seed, cfg))
        written += 1
    seconds = time.perf_counter() - t0
    kinds, actions, frames, unreadable = Counter(), Counter(), [], []
    for path in sorted(folder.glob("triplet_*.npz")):
        try:
            t = load_triplet(path)
        except (OSError, ValueError, KeyError) as err:  # reported, not fatal: a summary
            unreadable.append(f"{path.name}: {err}"[:200])
            continue
        meta = t["meta"]
        frames.append(max(len(t["source_joints"]), len(t["target_joints"])))
        kinds[meta["edit"]] += 1
        actions[meta["action"]] += 1
    summary = {"folder": str(folder), "seeds": [seeds.start, seeds.stop],
               "triplets": sum(kinds.values()), "written_now": written,
               "seconds_now": round(seconds, 2), "edit_kinds": len(kinds),
               "per_edit": dict(sorted(kinds.items())), "per_action": dict(actions),
               "frames_max": max(frames, default=0), "frames_mean": float(np.mean(frames or [0])),
               "unreadable": unreadable}
    write_atomic(folder / "summary.json", json.dumps(summary, indent=1) + "\n")
    print(f"{folder}: {summary['triplets']} triplets ({written} new in {seconds:.1f} s), "
          f"{len(kinds)} edit kinds")
    return 0


if __name__ == "__main__":
    sys.exit(main())
