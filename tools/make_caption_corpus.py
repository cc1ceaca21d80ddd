"""Write a captioned motion corpus for the text-to-motion transformer: one Motion NPZ per window.

    python tools/make_caption_corpus.py --out outputs/captions/train --seeds 0:1200 --cmu
    python tools/make_caption_corpus.py --out outputs/captions/heldout --seeds 100000:100150
    python tools/make_caption_corpus.py --out outputs/captions/train --seeds 0:1600 --mix everyday
    python tools/make_caption_corpus.py --out outputs/captions/train --seeds 2000:2600 --mix active

Each seed builds one compound programme with `hsi.synth.sequence.MotionSequence`: with `--mix
classic` (the default, `seed_*` files; `hsi.synth.classic`) walks at a slow, normal or fast pace,
idles, sit down / stand up on a chair, lie down / get up on a bed; with `--mix everyday`
(`day_*` files) `hsi.synth.everyday.everyday_programme` (circles, arcs, walking backwards,
side steps, turns on the spot, waving, raising the arms, pointing, clapping, punching, squats,
picking up, jumps, sitting, lying); `--mix active` (`act_*` files) the same with runs
(`ACTIVE_MIX`); `--mix broad` (`brd_*` files) the active mix with free poses (`BROAD_MIX`,
`hsi.synth.free_pose`). It cuts
`windows_per_seed` windows of 2.0-9.7 s from it (random lengths and places, so some overlap).
A window is captioned from itself: the synthesis phases are clipped to the window, mapped
to the caption vocabulary (`SYNTH_TO_CAPTION`) and handed to
`hsi.synth.language.describe_motion`, which measures steps, speed and direction on the window's
own frames. Window edges only fall where the body is standing, walking or at rest seated or
lying, or running at its pace (never in a run's start or stop), never inside a sit-down, a
stand-up, a gesture, a jump or any other move on the spot, so a caption never names half a move.
`text` is the canonical caption then 1-2 paraphrases (`hsi.synth.paraphrase`; with `--phrasing
real`, `hsi.synth.real_phrasing`: the subjects, tense and joins of real descriptions), one per line.

With `--cmu` the real training takes (msq.train.train_tokenizer's `cmu_train`) are cut into windows
too and captioned by `describe_motion` on detected segments (`segment_motion`); their KIT
caption, when the take has one, joins the text only if the window spans the annotated interval
(otherwise it would describe frames the window lacks) and is kept in meta either way.

Resumable: the windows of a seed are written last-first, so `seed_XXXXXX_w0.npz` existing means
the seed is complete and is skipped. Every file is written atomically (`Motion.save`).
`summary.json` (counts, caption vocabulary, lengths) is computed from the folder's files.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import zlib
from collections import Counter
from dataclasses import asdict, dataclass
from multiprocessing import Pool
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from make_motion_corpus import parse_seeds  # noqa: E402

from hsi.synth.classic import synth_programme  # noqa: E402
from hsi.synth.everyday import (  # noqa: E402
    ACTIVE_MIX,
    BROAD_MIX,
    PHASE_TO_CAPTION,
    everyday_programme,
)
from hsi.synth.language import describe_motion  # noqa: E402
from hsi.synth.paraphrase import paraphrases  # noqa: E402
from hsi.synth.segments import Segment, trunk_tilt  # noqa: E402
from msq.motion import Motion  # noqa: E402
from msq_hsi.atomic import write_atomic  # noqa: E402
from msq_hsi.paths import data_root  # noqa: E402

HELDOUT_START = 100000  # seeds from here up are held out; a training range must stay below
CMU_TRAIN = ("01_01", "131_01", "140_09", "74_12")  # as msq.train.train_tokenizer's cmu_train
# synthesis phase -> caption segment ("turn" is a step-turn on the spot; "stand up" and "get up"
# become the stand that describe_motion words from the state before it)
SYNTH_TO_CAPTION = {"walk": "walk", "turn": "stand", "stand": "stand", "sit": "sit",
                    "stand up": "stand", "lie": "lie", "get up": "stand", **PHASE_TO_CAPTION}
PROGRAMMES = {"classic": "seed", "everyday": "day", "active": "act",
              "broad": "brd"}  # --mix -> file prefix
MIXES = {"everyday": None, "active": ACTIVE_MIX, "broad": BROAD_MIX}
EDGE_OK = ("walk", "turn", "stand")  # phases a window may start or end in (plus sit/lie holds)


@dataclass(frozen=True)
class CorpusConfig:
    """Window and programme settings (module docstring)."""

    fps: float = 30.0
    windows_per_seed: int = 3
    min_s: float = 2.0          # 40 frames at 20 fps
    max_s: float = 9.7          # 195 frames at 20 fps (the transformer's limit is 196)
    min_walk_s: float = 0.5     # a walk fragment shorter than this at a window edge is standing
    sit_hold_band: float = 0.02  # m above the lowest pelvis: a seated body at rest
    lie_hold_deg: float = 10.0  # degrees below the flattest trunk: a lying body at rest
    max_paraphrases: int = 2
    phrasing: str = "engine"    # paraphrases: "engine" (hsi.synth.paraphrase) | "real" (its
    #                             clauses with the subjects, tense and joins of real descriptions)
    cmu_window_every_s: float = 4.0  # one CMU window per this many seconds of take
    tries: int = 200

    def __post_init__(self) -> None:
        if self.phrasing not in ("engine", "real"):
            raise ValueError(f"CorpusConfig.phrasing={self.phrasing!r}: expected 'engine' or "
                             "'real'")


def phase_spans(meta_segments: list[dict], num_frames: int) -> list[tuple[str, int, int, str]]:
    """(action, start, stop, target) per phase with `stop` the next phase's start (the
    sequence's segments share their join frame), covering `[0, num_frames)`."""
    out = []
    for k, s in enumerate(meta_segments):
        start = 0 if k == 0 else int(s["start"])
        stop = int(meta_segments[k + 1]["start"]) if k + 1 < len(meta_segments) else num_frames
        out.append((str(s["action"]), start, stop, str(s.get("target") or "")))
    return out


def rest_frames(joints: np.ndarray, action: str, start: int, stop: int,
                cfg: CorpusConfig) -> tuple[int, int]:
    """`[a, b)` of a sit or lie phase where the body is at rest (segments.py's hold rule)."""
    if action == "sit":
        z = joints[start:stop, 0, 2]
        rest = np.flatnonzero(z <= z.min() + cfg.sit_hold_band)
    else:
        tilt = trunk_tilt(joints[start:stop])
        rest = np.flatnonzero(tilt >= tilt.max() - cfg.lie_hold_deg)
    return start + int(rest[0]), start + int(rest[-1]) + 1


def edge_mask(motion: Motion, cfg: CorpusConfig) -> np.ndarray:
    """`(T,)` bool: frames a window may begin or end at (module docstring)."""
    ok = np.zeros(motion.num_frames, bool)
    spans = phase_spans(motion.meta["segments"], motion.num_frames)
    for (action, a, b, _), seg in zip(spans, motion.meta["segments"], strict=True):
        if action in EDGE_OK:
            ok[a:b] = True
        elif action == "run" and seg.get("steady"):  # inside a run at its pace, not its ends
            ok[int(seg["start"]) + seg["steady"][0]:int(seg["start"]) + seg["steady"][1]] = True
        elif action in ("sit", "lie"):
            r0, r1 = rest_frames(motion.joints, action, a, b, cfg)
            ok[r0:r1] = True
    return ok


def window_segments(motion: Motion, start: int, stop: int, cfg: CorpusConfig) -> list[Segment]:
    """The synthesis phases clipped to `[start, stop)`, in window frames and caption actions;
    neighbours of one action merge, walk fragments under `min_walk_s` become stands."""
    segs: list[Segment] = []
    for action, a, b, target in phase_spans(motion.meta["segments"], motion.num_frames):
        lo, hi = max(a, start), min(b, stop)
        if hi <= lo:
            continue
        kind = SYNTH_TO_CAPTION.get(action, "stand")
        if kind == "walk" and hi - lo < cfg.min_walk_s * motion.fps:
            kind = "stand"
        hold = None
        if kind in ("sit", "lie"):
            r0, r1 = rest_frames(motion.joints, action, a, b, cfg)
            hold = (max(r0, lo) - start, max(min(r1, hi), max(r0, lo) + 1) - start)
        seg = Segment(kind, lo - start, hi - start, hold, target or None)
        if segs and segs[-1].action == kind == "stand":
            segs[-1] = Segment("stand", segs[-1].start, seg.stop)
        else:
            segs.append(seg)
    return segs


def pick_windows(motion: Motion, rng: np.random.Generator, cfg: CorpusConfig,
                 ) -> list[tuple[int, int]]:
    """Up to `windows_per_seed` distinct `[start, stop)` windows with both edges allowed."""
    ok = edge_mask(motion, cfg)
    n = motion.num_frames
    lo_n, hi_n = round(cfg.min_s * motion.fps) + 1, round(cfg.max_s * motion.fps) + 1
    out: list[tuple[int, int]] = []
    for _ in range(cfg.tries):
        if len(out) == cfg.windows_per_seed or n < lo_n:
            break
        length = int(rng.integers(lo_n, min(hi_n, n) + 1))
        start = int(rng.integers(0, n - length + 1))
        if ok[start] and ok[start + length - 1] and (start, start + length) not in out:
            out.append((start, start + length))
    return out


def caption_text(canonical: str, rng: np.random.Generator, cfg: CorpusConfig,
                 extra: tuple[str, ...] = ()) -> str:
    """Canonical caption, then up to `max_paraphrases` distinct paraphrases, then `extra`."""
    count = int(rng.integers(1, cfg.max_paraphrases + 1))
    if cfg.phrasing == "real":
        from hsi.synth.real_phrasing import load_phrasing, real_paraphrases

        lines = [canonical, *real_paraphrases(canonical, rng, count, load_phrasing())]
    else:
        lines = [canonical, *paraphrases(canonical, rng, count)]
    return "\n".join([*lines, *(e for e in extra if e not in lines)])


def seed_windows(seed: int, cfg: CorpusConfig, mix: str = "classic") -> list[Motion]:
    """The captioned windows of one seed (module docstring); deterministic in `seed`."""
    if mix not in PROGRAMMES:
        raise ValueError(f"seed_windows: unknown mix {mix!r}; expected one of {list(PROGRAMMES)}")
    full = (synth_programme(seed, cfg.fps) if mix == "classic"
            else everyday_programme(seed, cfg.fps, MIXES[mix]))
    rng = np.random.default_rng([seed, 1])  # its own stream: the programme's draws stay put
    out = []
    for k, (a, b) in enumerate(pick_windows(full, rng, cfg)):
        win = full.slice(a, b)
        segs = window_segments(full, a, b, cfg)
        canonical = describe_motion(win, segs)
        meta = {"generator": "tools/make_caption_corpus.py", "programme": mix,
                "seed": int(seed), "window": k,
                "start": a, "stop": b, "source_frames": full.num_frames,
                "segments": [[s.action, s.start, s.stop, s.target, s.hold and list(s.hold)]
                             for s in segs],
                "stature": full.meta.get("stature")}
        out.append(win.copy(text=caption_text(canonical, rng, cfg), meta=meta))
    return out


def write_seed(args: tuple[int, str, CorpusConfig, str]) -> tuple[int, int]:
    """(windows written, windows skipped) for one seed; w0 is written last (resume marker)."""
    seed, out, cfg, mix = args
    folder, prefix = Path(out), PROGRAMMES[mix]
    if (folder / f"{prefix}_{seed:06d}_w0.npz").exists():
        return 0, 1
    wins = seed_windows(seed, cfg, mix)
    for k in reversed(range(len(wins))):
        wins[k].save(folder / f"{prefix}_{seed:06d}_w{k}.npz")
    return len(wins), 0


# -- real CMU takes -------------------------------------------------------------------------------
def load_take_captions(cmu: Path) -> dict:
    path = cmu / "captions.json"
    return json.loads(path.read_text()) if path.is_file() else {}


def cmu_windows(take: Motion, name: str, captions: dict, cfg: CorpusConfig) -> list[Motion]:
    """Windows of one real take (resampled to `cfg.fps`), captioned from detected segments."""
    take = take.resample(cfg.fps)
    rng = np.random.default_rng([zlib.crc32(name.encode()), 2])
    n, fps = take.num_frames, take.fps
    count = max(1, math.ceil(take.duration / cfg.cmu_window_every_s))
    hi_n = min(round(cfg.max_s * fps) + 1, n)
    lo_n = min(round(cfg.min_s * fps) + 1, hi_n)
    notes = captions.get(name, {}).get("annotations", [])
    out = []
    for k in range(count):
        length = int(rng.integers(lo_n, hi_n + 1))
        a = int(rng.integers(0, n - length + 1))
        win = take.slice(a, a + length)
        t0, t1 = a / fps, (a + length - 1) / fps
        spans = [x["text"] for x in notes if x["start_s"] >= t0 - 0.5 and x["end_s"] <= t1 + 0.5]
        text = caption_text(describe_motion(win), rng, cfg, tuple(spans))
        meta = {"generator": "tools/make_caption_corpus.py", "cmu_take": name, "window": k,
                "start": a, "stop": a + length, "take_captions": [x["text"] for x in notes],
                "source": "CMU Graphics Lab Motion Capture Database (mocap.cs.cmu.edu)"}
        out.append(win.copy(text=text, meta=meta))
    return out


def write_cmu(folder: Path, cmu: Path, cfg: CorpusConfig) -> tuple[int, str]:
    """(windows written, skip reason or "") for the CMU training takes."""
    if not cmu.is_dir():
        return 0, f"{cmu} is absent (real CMU takes live in ../shared/data/cmu): skipped"
    from msq.train.data import load_cmu

    captions, written = load_take_captions(cmu), 0
    for name, take in zip(CMU_TRAIN, load_cmu(cmu, CMU_TRAIN), strict=True):
        if (folder / f"cmu_{name}_w0.npz").exists():
            continue
        wins = cmu_windows(take, name, captions, cfg)
        for k in reversed(range(len(wins))):
            wins[k].save(folder / f"cmu_{name}_w{k}.npz")
        written += len(wins)
    return written, ""


# -- summary --------------------------------------------------------------------------------------
def summarize(folder: Path, cfg: CorpusConfig, seeds: range, extra: dict) -> dict:
    """Counts, caption vocabulary and 20 fps length histogram over every window file."""
    lengths, words, canon, lines = [], Counter(), Counter(), 0
    n_synth = n_cmu = 0
    unreadable = []
    for path in sorted(folder.glob("*.npz")):
        try:
            with np.load(path, allow_pickle=False) as d:
                frames, fps, text = int(d["joints"].shape[0]), float(d["fps"]), str(d["text"])
        except (OSError, ValueError, KeyError) as err:  # reported, not fatal: a summary
            unreadable.append(f"{path.name}: {err}"[:200])
            continue
        n_cmu += path.name.startswith("cmu_")
        n_synth += path.name.startswith(tuple(f"{p}_" for p in PROGRAMMES.values()))
        lengths.append(int(math.floor((frames - 1) / fps * 20 + 1e-6)) + 1)
        caps = text.split("\n")
        canon[caps[0]] += 1
        lines += len(caps)
        for c in caps:
            words.update(c.lower().replace(",", " ").replace(".", " ").split())
    edges = list(range(40, 200, 20)) + [200]
    hist, _ = np.histogram(lengths, bins=edges)
    n = max(len(lengths), 1)
    return {"folder": str(folder), "seeds": [seeds.start, seeds.stop], "samples": len(lengths),
            "synthetic": n_synth, "cmu": n_cmu, "caption_lines": lines,
            "unique_canonical_captions": len(canon),
            "canonical_diversity": round(len(canon) / n, 4), "vocabulary_size": len(words),
            "frames_20fps": {"min": min(lengths, default=0), "max": max(lengths, default=0),
                             "bin_edges": edges, "counts": hist.tolist()},
            "unreadable": unreadable, "config": asdict(cfg), **extra}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", required=True, help="folder for the window NPZ files")
    ap.add_argument("--seeds", default="0:1200", help="seed range A:B (B exclusive)")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--windows", type=int, default=CorpusConfig.windows_per_seed,
                    help="windows per seed")
    ap.add_argument("--mix", choices=sorted(PROGRAMMES), default="classic",
                    help="programme: classic (walk, sit, lie, hold: the HUMANISE actions) or "
                         "everyday (hsi.synth.everyday: circles, backwards, side steps, turns, "
                         "gestures, crouches, jumps, ...) or active (everyday with runs) or broad "
                         "(active with free poses, hsi.synth.free_pose)")
    ap.add_argument("--cmu", action="store_true", help="also cut windows of the real CMU takes")
    ap.add_argument("--cmu-dir", default=str(data_root() / "cmu"))
    ap.add_argument("--phrasing", choices=["engine", "real"], default="engine",
                    help="paraphrases: the engine's word lists, or the same clauses with the "
                         "subjects, tense and joins measured on the real descriptions of "
                         "../shared/data/text (hsi.synth.real_phrasing)")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)
    if args.phrasing == "real":
        from hsi.synth.real_phrasing import PhrasingError, load_phrasing

        try:
            load_phrasing()
        except (FileNotFoundError, PhrasingError) as err:
            ap.error(f"--phrasing real: {err}")
    seeds = parse_seeds(args.seeds)
    if seeds.start < HELDOUT_START < seeds.stop:
        ap.error(f"--seeds {args.seeds} straddles the held-out start {HELDOUT_START}: "
                 f"train seeds must be < {HELDOUT_START}, held-out seeds >= it")
    if args.workers < 1 or args.windows < 1:
        ap.error(f"--workers and --windows must be >= 1, got {args.workers}, {args.windows}")
    cfg = CorpusConfig(windows_per_seed=args.windows, phrasing=args.phrasing)
    folder = Path(args.out)
    folder.mkdir(parents=True, exist_ok=True)
    from tqdm import tqdm

    jobs = [(s, str(folder), cfg, args.mix) for s in seeds]
    written = skipped = 0
    bar = tqdm(total=len(jobs), unit="seed", disable=args.quiet, dynamic_ncols=True)
    if args.workers == 1:
        results = map(write_seed, jobs)
    else:
        pool = Pool(args.workers)
        results = pool.imap(write_seed, jobs, chunksize=4)
    for w, s in results:
        written, skipped = written + w, skipped + s
        bar.update()
    bar.close()
    if args.workers > 1:
        pool.close()
        pool.join()
    extra = {"written_now": written, "seeds_skipped_existing": skipped}
    if args.cmu:
        n_cmu, reason = write_cmu(folder, Path(args.cmu_dir), cfg)
        extra.update(cmu_written_now=n_cmu, cmu_skipped=reason)
        if reason:
            print(reason)
    summary = summarize(folder, cfg, seeds, extra)
    write_atomic(folder / "summary.json", json.dumps(summary, indent=1) + "\n")
    print(f"{folder}: {summary['samples']} windows ({written} new), "
          f"{summary['unique_canonical_captions']} unique canonical captions, "
          f"vocabulary {summary['vocabulary_size']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
