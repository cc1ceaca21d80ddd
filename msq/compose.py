"""Motion composition on MSQ token ids (the paper's Sec. 4.2), and the `msq compose` verb.

Both compositions are pure functions on id lists (one entry per scale, as
`MSQTokenizer.encode` returns them: `(n_s,)` for one motion or `(B, n_s_max)` padded with -1):

- temporal: per scale s, the first i_s tokens of A then the rest of B, `[a_{s,1:i}; b_{s,i+1:n_s}]`,
  with i_s = round(at * n_s) (half up) so the cut sits at the same physical time on every scale;
- spatial: scales 1..s from A, s+1..S from B (`scale=s`, a count, so the paper's 1-based s):
  A's coarse body parts (pelvis, torso, ...) with B's finer detail.

Both need A and B to have the same token counts per scale, i.e. the same number of latent steps;
the CLI crops the longer motion to the shorter one (and says so). Decoding the result is the
tokenizer's `decode`; `compose_features` does encode -> compose -> decode in one call.

    msq compose a=A.npz b=B.npz mode=temporal at=0.5 checkpoint=DIR out=OUT.npz
    msq compose a=A.npz b=B.npz mode=spatial scale=2 checkpoint=DIR out=OUT.npz

The inputs are Motion NPZ files; they are resampled explicitly to the checkpoint's frame rate
(20 fps for h3d263, 30 fps for joints66) and encoded with its representation.

Re-harmonisation (`reharmonise=true`, needs a generator bundle `generator=DIR`, whose tokenizer
then encodes A and B): after composing, the tokens around the seam are re-masked and the
masked transformer regenerates them with every other token fixed (`msq.tasks.reharmonise`).
Temporal: on every scale the tokens whose centre (k + 0.5) / n_s lies within `window` / 2 of
the cut `at` (`seam_mask`). Spatial: all tokens of the `width` scales after the cut, i.e. B's
coarsest scales `scale .. scale + width - 1` (0-based; `boundary_mask`), so A's coarse parts stay
exactly as they were and B's detail is redrawn to fit them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch
from torch import Tensor

from msq.config import ConfigError

if TYPE_CHECKING:
    from msq.motion import Motion
    from msq.tokenizer import MSQTokenizer

MODES = ("temporal", "spatial")
USAGE = ("msq compose a=A.npz b=B.npz mode=temporal at=0.5|mode=spatial scale=2 "
         "checkpoint=DIR out=OUT.npz")


def _as_ids(ids: Sequence[Tensor], name: str) -> list[Tensor]:
    out = [torch.as_tensor(i) for i in ids]
    if not out or any(i.ndim not in (1, 2) or i.dtype.is_floating_point for i in out):
        raise ValueError(f"{name}: expected a non-empty list of integer id tensors, one per scale")
    return out


def _check_pair(ids_a: Sequence[Tensor], ids_b: Sequence[Tensor]) -> tuple[list, list]:
    a, b = _as_ids(ids_a, "ids_a"), _as_ids(ids_b, "ids_b")
    if len(a) != len(b):
        raise ValueError(f"A has ids for {len(a)} scales, B for {len(b)}: expected the same "
                         "tokenizer for both")
    for s, (x, y) in enumerate(zip(a, b, strict=True)):
        if x.shape != y.shape or not torch.equal(x >= 0, y >= 0):
            raise ValueError(f"scale {s}: A and B have different token counts "
                             f"({tuple(x.shape)} vs {tuple(y.shape)} or different padding); "
                             "crop both motions to the same length first")
    return a, b


def split_index(count: int | Tensor, at: float) -> int | Tensor:
    """Tokens taken from A out of `count`: round(at * count), halves up, in [0, count]."""
    if not 0.0 <= at <= 1.0:
        raise ValueError(f"at={at}: expected a fraction in [0, 1]")
    if isinstance(count, Tensor):
        return torch.clamp(torch.floor(at * count + 0.5).to(torch.int64), max=count)
    return min(int(np.floor(at * count + 0.5)), int(count))


def temporal_compose(ids_a: Sequence[Tensor], ids_b: Sequence[Tensor], at: float = 0.5
                     ) -> list[Tensor]:
    """Per scale `[a_{s,1:i_s}; b_{s,i_s+1:n_s}]` with i_s = `split_index(n_s, at)`; `at` is the
    fraction of the motion taken from A. Shapes and padding as in the inputs (new tensors)."""
    a, b = _check_pair(ids_a, ids_b)
    out = []
    for x, y in zip(a, b, strict=True):
        counts = (x >= 0).sum(-1, keepdim=True)  # real tokens per motion, () or (B, 1)
        cut = split_index(counts, at)
        from_a = torch.arange(x.shape[-1], device=x.device) < cut
        out.append(torch.where(from_a, x, y))
    return out


def spatial_compose(ids_a: Sequence[Tensor], ids_b: Sequence[Tensor], scale: int
                    ) -> list[Tensor]:
    """Scales 1..`scale` (the first `scale` entries) from A, the rest from B (copies)."""
    a, b = _check_pair(ids_a, ids_b)
    if not 0 <= scale <= len(a):
        raise ValueError(f"scale={scale}: expected the number of scales taken from A, "
                         f"0..{len(a)}")
    return [t.clone() for t in a[:scale] + b[scale:]]


def compose_ids(ids_a: Sequence[Tensor], ids_b: Sequence[Tensor], mode: str, *,
                at: float = 0.5, scale: int = 1) -> list[Tensor]:
    """`temporal_compose` (uses `at`) or `spatial_compose` (uses `scale`) by `mode`."""
    if mode == "temporal":
        return temporal_compose(ids_a, ids_b, at)
    if mode == "spatial":
        return spatial_compose(ids_a, ids_b, scale)
    raise ValueError(f"mode={mode!r}: expected one of {list(MODES)}")


def compose_features(tokenizer: MSQTokenizer, feats_a: np.ndarray | Tensor,
                     feats_b: np.ndarray | Tensor, mode: str, *, at: float = 0.5,
                     scale: int = 1) -> Tensor:
    """Raw features `(T, D)` of A and B (cropped to the shorter one) -> composed raw features
    `(T, D)`: encode both, compose the ids, decode."""
    frames = min(len(feats_a), len(feats_b))
    ids_a = tokenizer.encode(feats_a[:frames])
    ids_b = tokenizer.encode(feats_b[:frames])
    ids = compose_ids(ids_a, ids_b, mode, at=at, scale=scale)
    return tokenizer.decode(ids, lengths=[frames])


def seam_mask(counts: Sequence[int], at: float, window: float) -> list[Tensor]:
    """Per scale `(n_s,)` bool: True for tokens whose centre time (k + 0.5) / n_s is within
    `window` / 2 of the cut `at` (fractions of the motion). At least the token at the cut is
    taken on every scale, so a narrow window still touches each scale's seam."""
    if not 0.0 <= at <= 1.0 or not 0.0 < window <= 1.0:
        raise ValueError(f"at={at}, window={window}: expected at in [0, 1] and window in (0, 1]")
    out = []
    for n in counts:
        centre = (torch.arange(n, dtype=torch.float64) + 0.5) / n
        near = (centre - at).abs() <= window / 2
        cut = int(split_index(int(n), at))   # first token taken from B
        near[max(cut - 1, 0): cut + 1] = True  # A's last and B's first token
        out.append(near)
    return out


def boundary_mask(counts: Sequence[int], scale: int, width: int = 1) -> list[Tensor]:
    """Per scale `(n_s,)` bool: True on every token of scales `scale .. scale + width - 1`
    (0-based; with `spatial_compose(scale=scale)` these are B's coarsest scales)."""
    if not 0 <= scale < len(counts) or width < 1:
        raise ValueError(f"scale={scale}, width={width}: expected 0 <= scale < {len(counts)} "
                         "(B must contribute a scale) and width >= 1")
    return [torch.full((n,), scale <= s < scale + width, dtype=torch.bool)
            for s, n in enumerate(counts)]


# ---- CLI --------------------------------------------------------------------------------------


@dataclass
class ComposeConfig:
    a: str = "???"            # first motion (.npz, .bvh, .npy): the start / the coarse scales
    b: str = "???"            # second motion (.npz, .bvh, .npy)
    mode: str = "temporal"    # temporal | spatial
    at: float = 0.5           # temporal: fraction of the motion taken from A
    scale: int = 1            # spatial: scales 1..scale from A, the rest from B
    checkpoint: str | None = None  # tokenizer folder (config.json + model.safetensors)
    out: str = "???"          # output Motion NPZ
    reharmonise: bool = False  # regenerate the seam with a generator bundle
    generator: str = "checkpoints/msq-t2m"  # generator bundle (reharmonise=true)
    text: str | None = None   # text condition for the regeneration
    window: float = 0.2       # temporal: fraction of the motion re-masked around the cut
    width: int = 1            # spatial: scales re-masked after the cut
    steps: int = 5            # sampling iterations of the regeneration (reharmonise=true)
    seed: int = 0             # seed of the regeneration
    video: str | None = None  # optional MP4 of the result


def parse_overrides(overrides: Sequence[str]) -> ComposeConfig:
    """`key=value` strings -> ComposeConfig (strings verbatim as in every verb; ConfigError),
    the outputs checked for writing before anything is loaded."""
    from msq.config import compose
    from msq_hsi.atomic import check_output

    for o in overrides:  # the mode first: it decides which other keys matter
        key, eq, value = o.partition("=")
        if eq and key == "mode" and value not in MODES:
            raise ConfigError(f"compose: mode={value!r}; expected one of {list(MODES)}")
    try:
        cfg = compose(None, overrides, ComposeConfig, name="compose")
    except ConfigError as err:
        raise ConfigError(f"{err}; usage: {USAGE}" if "missing" in str(err) else str(err)) \
            from None
    if cfg.checkpoint is None and not cfg.reharmonise:
        raise ConfigError(f"compose: missing checkpoint= (or reharmonise=true generator=DIR); "
                          f"usage: {USAGE}")
    if not 0.0 <= cfg.at <= 1.0:
        raise ConfigError(f"compose: at={cfg.at:g}: expected a fraction in [0, 1]")
    # the regeneration's settings are checked whether or not reharmonise=true uses them, so a
    # wrong value is never accepted in silence (and a later reharmonise=true run is not the
    # first to hear of it)
    if not 0.0 < cfg.window <= 1.0:
        raise ConfigError(f"compose: window={cfg.window:g}: expected the re-masked fraction of "
                          "the motion, in (0, 1]")
    if cfg.width < 1:
        raise ConfigError(f"compose: width={cfg.width}: expected at least 1 scale re-masked")
    if cfg.steps < 1:
        raise ConfigError(f"compose: steps={cfg.steps}: expected at least 1 sampling iteration")
    check_output(cfg.out, "out", (".npz",))
    if cfg.video is not None:
        check_output(cfg.video, "video", (".mp4",))
    return cfg


def _features(motion: Motion, tokenizer: MSQTokenizer, name: str) -> np.ndarray:
    rep = tokenizer.representation
    if abs(motion.fps - tokenizer.fps) > 1e-6:
        print(f"{name}: resampling {motion.fps:g} -> {tokenizer.fps:g} fps (the checkpoint's rate)")
        motion = motion.resample(tokenizer.fps)
    return rep.encode(motion.joints)


def main(overrides: Sequence[str]) -> None:
    """`msq compose ...`: read A and B, compose their tokens, decode, write a Motion NPZ."""
    from msq.io import read_motion
    from msq.motion import Motion
    from msq.tokenizer import MSQTokenizer

    cfg = parse_overrides(overrides)
    for key in ("a", "b"):  # both inputs exist before a model is loaded
        if not Path(getattr(cfg, key)).is_file():
            raise FileNotFoundError(f"{key}={getattr(cfg, key)}: motion file not found")
    gen = None
    if cfg.reharmonise:
        from msq.transformer_io import load_generator

        gen = load_generator(cfg.generator)
        tokenizer = gen.tokenizer
    else:
        tokenizer = MSQTokenizer.from_pretrained(cfg.checkpoint)
    feats_a = _features(read_motion(cfg.a), tokenizer, "a")
    feats_b = _features(read_motion(cfg.b), tokenizer, "b")
    if len(feats_a) != len(feats_b):
        print(f"cropping both motions to {min(len(feats_a), len(feats_b))} feature frames "
              f"(a has {len(feats_a)}, b has {len(feats_b)})")
    if gen is None:
        feats = compose_features(tokenizer, feats_a, feats_b, cfg.mode, at=cfg.at,
                                 scale=cfg.scale)
        regenerated = 0
    else:
        feats, regenerated = _reharmonised_features(gen, feats_a, feats_b, cfg)
    joints = tokenizer.representation.decode(feats.cpu().numpy())
    how = f"at={cfg.at}" if cfg.mode == "temporal" else f"scale={cfg.scale}"
    meta = {"composed": {"a": cfg.a, "b": cfg.b, "mode": cfg.mode, "at": cfg.at,
                         "scale": cfg.scale, "checkpoint": cfg.checkpoint,
                         "reharmonise": cfg.reharmonise, "regenerated_tokens": regenerated}}
    motion = Motion(joints=joints, fps=tokenizer.fps, text=cfg.text or
                    f"{cfg.mode} composition ({how})", meta=meta)
    if cfg.video:
        from msq.skeleton_video import write_video

        write_video(motion.joints, cfg.video, motion.fps, title=motion.text)
    out = motion.save(cfg.out)
    extra = f", {regenerated} seam tokens regenerated" if gen is not None else ""
    print(f"{cfg.mode} composition ({how}) of {cfg.a} and {cfg.b} -> {out}: "
          f"{len(joints)} frames at {tokenizer.fps:g} fps{extra}")


def _reharmonised_features(gen, feats_a: np.ndarray, feats_b: np.ndarray, cfg: ComposeConfig
                           ) -> tuple[Tensor, int]:
    """Compose A and B with `gen`'s tokenizer, re-mask the seam, regenerate, decode."""
    from msq.tasks import reharmonise

    frames = min(len(feats_a), len(feats_b))
    tok = gen.tokenizer
    ids = compose_ids(tok.encode(feats_a[:frames]), tok.encode(feats_b[:frames]), cfg.mode,
                      at=cfg.at, scale=cfg.scale)
    counts = [len(i) for i in ids]
    regen = (seam_mask(counts, cfg.at, cfg.window) if cfg.mode == "temporal"
             else boundary_mask(counts, cfg.scale, cfg.width))
    new = reharmonise(gen, ids, regen, text=cfg.text, steps=cfg.steps, seed=cfg.seed)
    return tok.decode(new, lengths=[frames])[0], int(sum(int(r.sum()) for r in regen))
