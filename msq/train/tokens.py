"""Token datasets for the masked transformer: motions tokenized once, captions embedded once.

t2m: a folder of Motion NPZ files whose `text` holds one or more captions separated by "\\n";
every (motion clip, caption) is one training pair. edit: a folder of NPZ triplets with keys
`source_joints (T1, 22, 3)`, `target_joints (T2, 22, 3)`, `fps`, `text` (the instruction, "\\n"
separated paraphrases), `meta`; a pair is (triplet, paraphrase), the source's ids its condition.

Each motion is resampled to the tokenizer's rate and encoded (its representation, whole, as the
tokenizer trainer does); a motion longer than `max_frames` gives fixed crops of `max_frames`
every `crop_stride` frames (the tail covered), chosen once, so the dataset is a fixed list and
the data position of a run is (epoch, batch). Edit triplets keep the first `max_frames` of both
motions (their frames correspond, so a shared start keeps them aligned).

Caches (NPZ, no pickle) under `cache_dir`: `tokens-<key>.npz` keyed by a hash of the tokenizer's
weights and config, the file names and sizes, the task and the crop settings; `text-<key>.npz`
keyed by the text model folder, the captions and whether word tokens are kept. A resumed run
finds both and encodes nothing.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import Tensor

from msq.motion import Motion, validate_fps, validate_joints
from msq.tokenizer import MSQTokenizer
from msq.transformer import Condition
from msq_hsi.atomic import atomic_path

TASKS = ("t2m", "edit")


def split_captions(text: str) -> list[str]:
    """"a\\nb\\n" -> ["a", "b"] (stripped, empty lines dropped)."""
    return [c.strip() for c in text.split("\n") if c.strip()]


def crop_starts(frames: int, max_frames: int, stride: int) -> list[int]:
    """Starts of the fixed crops of a `frames`-long motion: [0] when it fits, else every
    `stride` frames plus one ending at the last frame."""
    if frames <= max_frames:
        return [0]
    starts = list(range(0, frames - max_frames + 1, max(1, stride)))
    if starts[-1] != frames - max_frames:
        starts.append(frames - max_frames)
    return starts


@dataclass
class Clip:
    """One motion to tokenize: `features (T, D)`; `source` features for edit; `captions`."""

    name: str
    features: np.ndarray
    captions: list[str]
    source: np.ndarray | None = None


def _features(tokenizer: MSQTokenizer, joints: np.ndarray, fps: float) -> np.ndarray:
    m = Motion(joints, fps).resample(tokenizer.fps)
    return tokenizer.representation.encode(m.joints).astype(np.float32)


def read_clips(folder: str | Path, tokenizer: MSQTokenizer, task: str, max_frames: int,
               crop_stride: int, limit: int | None = None) -> tuple[list[Clip], list[Path]]:
    """The folder's NPZ files -> clips (cropped features and their captions) and the files."""
    if task not in TASKS:
        raise ValueError(f"task must be one of {TASKS}, got {task!r}")
    folder = Path(folder)
    if not folder.is_dir():
        tool = "make_edit_corpus.py" if task == "edit" else "make_caption_corpus.py"
        raise FileNotFoundError(f"token data folder not found: {folder} (make one with "
                                f"tools/{tool} --out FOLDER)")
    paths = sorted(folder.glob("*.npz"))[:limit]
    if not paths:
        raise FileNotFoundError(f"{folder}: no .npz files")
    min_frames = tokenizer.downsample + 1  # h3d263 drops a frame; one latent step at least
    clips: list[Clip] = []
    for p in paths:
        if task == "t2m":
            m = Motion.load(p)
            caps = split_captions(m.text)
            if not caps:
                raise ValueError(f"{p}: empty text; every motion needs at least one caption "
                                 "(captions separated by newlines)")
            feats = _features(tokenizer, m.joints, m.fps)
            if len(feats) < min_frames:
                continue
            for s in crop_starts(len(feats), max_frames, crop_stride):
                clips.append(Clip(f"{p.stem}@{s}", feats[s:s + max_frames], caps))
            continue
        with np.load(p, allow_pickle=False) as z:
            missing = {"source_joints", "target_joints", "fps", "text"} - set(z.files)
            if missing:
                raise ValueError(f"{p}: an edit triplet needs keys source_joints, "
                                 f"target_joints, fps, text; missing {sorted(missing)}")
            fps = validate_fps(z["fps"], where=f"{p}: fps")
            src = validate_joints(z["source_joints"], where=f"{p}: source_joints")
            tgt = validate_joints(z["target_joints"], where=f"{p}: target_joints")
            caps = split_captions(str(z["text"]))
        if not caps:
            raise ValueError(f"{p}: empty edit instruction text")
        fs, ft = _features(tokenizer, src, fps), _features(tokenizer, tgt, fps)
        if min(len(fs), len(ft)) < min_frames:
            continue
        clips.append(Clip(p.stem, ft[:max_frames], caps, fs[:max_frames]))
    if not clips:
        raise ValueError(f"{folder}: no motion of at least {min_frames} frames at "
                         f"{tokenizer.fps:g} fps")
    return clips, paths


def _hash(*parts: object) -> str:
    h = hashlib.sha256()
    for part in parts:
        h.update(part if isinstance(part, bytes) else json.dumps(part, sort_keys=True).encode())
    return h.hexdigest()[:16]


def tokenizer_digest(tokenizer: MSQTokenizer) -> str:
    """Hash of the tokenizer's weights, statistics and config."""
    sd = tokenizer.state_dict()
    return _hash(json.dumps(tokenizer.config.__dict__, sort_keys=True, default=str).encode(),
                 *[k.encode() + sd[k].detach().cpu().numpy().tobytes() for k in sorted(sd)])


@torch.no_grad()
def tokenize(tokenizer: MSQTokenizer, feats: Sequence[np.ndarray], batch: int = 64
             ) -> list[np.ndarray]:
    """Features of N motions -> ids per scale (N, n_s_max) int64, -1 padded."""
    rows: list[list[np.ndarray]] = []
    for a in range(0, len(feats), batch):
        part = feats[a:a + batch]
        width = max(len(f) for f in part)
        x = np.zeros((len(part), width, part[0].shape[1]), np.float32)
        for i, f in enumerate(part):
            x[i, :len(f)] = f
        ids = tokenizer.encode(x, np.array([len(f) for f in part]))
        rows.append([t.cpu().numpy() for t in ids])
    out = []
    for s in range(tokenizer.num_scales):
        width = max(r[s].shape[1] for r in rows)
        out.append(np.concatenate([np.pad(r[s], ((0, 0), (0, width - r[s].shape[1])),
                                          constant_values=-1) for r in rows]))
    return out


@dataclass
class TextBank:
    """Embeddings of unique texts: `sentence (U, D)`; word tokens flat `words (sum L, D)` with
    `offsets (U + 1,)` (None when only sentences are kept)."""

    texts: list[str]
    sentence: np.ndarray
    words: np.ndarray | None
    offsets: np.ndarray | None


def embed_texts(texts: Sequence[str], text_model: str | None, words: bool, cache_dir: Path,
                batch: int = 64) -> TextBank:
    """Embed each text once with msq.text.TextEncoder (cached in cache_dir/text-<key>.npz)."""
    texts = list(texts)
    path = cache_dir / f"text-{_hash(str(text_model), texts, words)}.npz"
    if path.is_file():
        with np.load(path, allow_pickle=False) as z:
            return TextBank(texts, z["sentence"], z["words"] if words else None,
                            z["offsets"] if words else None)
    from msq.text import TextEncoder

    enc = TextEncoder(text_model, cache_size=0)
    sent, toks = [], []
    for a in range(0, len(texts), batch):
        s, w, m = enc.encode(texts[a:a + batch])
        sent.append(s.numpy())
        toks += [w[i, m[i]].numpy() for i in range(len(s))]
    sentence = np.concatenate(sent).astype(np.float32)
    offsets = np.concatenate([[0], np.cumsum([len(t) for t in toks])]).astype(np.int64)
    flat = np.concatenate(toks).astype(np.float32)
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, sentence=sentence, words=flat if words else np.zeros((0, 1), np.float32),
                 offsets=offsets)
    return TextBank(texts, sentence, flat if words else None, offsets if words else None)


@dataclass
class TokenBatch:
    ids: list[Tensor]       # per scale (B, n_s) targets, -1 padded
    cond: Condition
    frames: Tensor          # (B,) frames of each target motion (length-estimator target)


class TokenPairs(torch.utils.data.Dataset):
    """(clip, caption) pairs over tokenized clips and embedded captions; `batch(indices)`."""

    def __init__(self, ids: list[np.ndarray], frames: np.ndarray, captions: list[list[int]],
                 bank: TextBank, source: list[np.ndarray] | None = None) -> None:
        self.ids, self.frames, self.bank, self.source = ids, frames, bank, source
        self.pairs = [(c, t) for c, caps in enumerate(captions) for t in caps]
        self.num_clips = len(frames)

    def __len__(self) -> int:
        return len(self.pairs)

    def __getitem__(self, i: int) -> tuple[int, int]:
        return self.pairs[i]

    @staticmethod
    def _take(ids: list[np.ndarray], rows: list[int]) -> list[Tensor]:
        out = []
        for t in ids:
            sel = t[rows]
            width = max(1, int((sel >= 0).sum(1).max()))
            out.append(torch.from_numpy(np.ascontiguousarray(sel[:, :width])))
        return out

    def batch(self, indices: Sequence[int]) -> TokenBatch:
        clips = [self.pairs[int(i)][0] for i in indices]
        texts = [self.pairs[int(i)][1] for i in indices]
        b = self.bank
        cond = Condition(text=torch.from_numpy(b.sentence[texts]))
        if b.words is not None and b.offsets is not None:
            lens = [int(b.offsets[t + 1] - b.offsets[t]) for t in texts]
            words = torch.zeros(len(texts), max(lens), b.words.shape[1])
            mask = torch.zeros(len(texts), max(lens), dtype=torch.bool)
            for i, (t, n) in enumerate(zip(texts, lens, strict=True)):
                words[i, :n] = torch.from_numpy(b.words[b.offsets[t]:b.offsets[t] + n])
                mask[i, :n] = True
            cond.words, cond.words_mask = words, mask
        if self.source is not None:
            cond.source = self._take(self.source, clips)
        return TokenBatch(self._take(self.ids, clips), cond,
                          torch.from_numpy(self.frames[clips].astype(np.int64)))


def build_pairs(folder: str | Path, tokenizer: MSQTokenizer, task: str, cache_dir: str | Path,
                *, max_frames: int = 196, crop_stride: int = 98, text_model: str | None = None,
                words: bool = True, limit: int | None = None) -> TokenPairs:
    """Read, tokenize (or load the cache) and embed one folder -> TokenPairs."""
    cache_dir = Path(cache_dir)
    paths = sorted(Path(folder).glob("*.npz"))[:limit] if Path(folder).is_dir() else []
    key = _hash(tokenizer_digest(tokenizer), [(p.name, p.stat().st_size) for p in paths], task,
                max_frames, crop_stride)
    path = cache_dir / f"tokens-{key}.npz"
    if path.is_file():
        with np.load(path, allow_pickle=False) as z:
            ids = [z[f"ids_{s}"] for s in range(tokenizer.num_scales)]
            source = ([z[f"source_{s}"] for s in range(tokenizer.num_scales)]
                      if task == "edit" else None)
            frames, caps = z["frames"], json.loads(str(z["captions"]))
    else:
        clips, _ = read_clips(folder, tokenizer, task, max_frames, crop_stride, limit)
        ids = tokenize(tokenizer, [c.features for c in clips])
        source = (tokenize(tokenizer, [c.source for c in clips if c.source is not None])
                  if task == "edit" else None)
        frames = np.array([len(c.features) for c in clips], np.int64)
        caps = [c.captions for c in clips]
        arrays = {f"ids_{s}": t for s, t in enumerate(ids)}
        arrays.update({f"source_{s}": t for s, t in enumerate(source or [])})
        with atomic_path(path) as tmp, open(tmp, "wb") as fh:
            np.savez(fh, frames=frames, captions=np.str_(json.dumps(caps)),
                     names=np.array([c.name for c in clips]), **arrays)
    texts = list(dict.fromkeys(t for cs in caps for t in cs))
    where = {t: i for i, t in enumerate(texts)}
    bank = embed_texts(texts, text_model, words, cache_dir)
    return TokenPairs(ids, frames, [[where[t] for t in cs] for cs in caps], bank, source)
