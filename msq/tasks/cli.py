"""The `msq generate | control | inpaint | edit` verbs: configs/<verb>.yaml typed by the
dataclasses below, a Motion NPZ (and optionally an MP4) written atomically, and a one-line
summary. Every input is checked before anything is written, so an error leaves no output."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, TypeVar

import numpy as np

from msq.config import ConfigError, compose
from msq.motion import Motion
from msq.tasks.common import TaskError

if TYPE_CHECKING:
    from msq.transformer_io import Generator

C = TypeVar("C", bound="SamplingConfig")


@dataclass
class SamplingConfig:
    checkpoint: str = "checkpoints/msq-t2m"  # generator bundle (msq.transformer_io)
    text_model: str | None = None            # text-encoder folder; None = the bundle's
    out: str = "???"                         # output Motion NPZ
    video: str | None = None                 # optional MP4 of the result
    steps: int = 5                           # K sampling iterations
    cfg: float = 4.0                         # classifier-free guidance scale (1 = none)
    temperature: float = 1.0
    top_k: int | None = None
    seed: int = 0
    precision: str = "fp32"                  # fp32 | bf16 (autocast; faster, not bit-exact)

    def sampling(self) -> dict:
        """The keyword arguments every task function takes for its sampler."""
        return {"steps": self.steps, "temperature": self.temperature, "top_k": self.top_k,
                "cfg_scale": self.cfg, "seed": self.seed, "precision": self.precision}


@dataclass
class GenerateConfig(SamplingConfig):
    text: str = "???"
    length: int | None = None   # frames at the tokenizer's fps; None = the length estimator
    num: int = 1                # samples of the text (outputs OUT_0.npz, OUT_1.npz, ...)


@dataclass
class ControlConfig(SamplingConfig):
    trajectory: str = "???"     # .npy (T, 3) pelvis positions, metres, z-up, 20 fps
    text: str | None = None
    length: int | None = None   # frames >= T (padding beyond the trajectory); None = T
    heading: str = "travel"     # travel (root faces where the pelvis goes) | none (root rotation 0)
    root: str = "trajectory"    # trajectory (pelvis follows exactly) | generated (decoded root)


@dataclass
class InpaintConfig(SamplingConfig):
    source: str = "???"         # .npz or .bvh motion
    mode: str = "prefix"        # prefix | suffix | inbetween | upper | lower
    text: str | None = None
    keep: float | None = None   # temporal modes: fraction of frames kept (default 0.3)
    fps: float | None = None    # the source's frame rate when its file stores none


@dataclass
class EditConfig(SamplingConfig):
    source: str = "???"
    text: str = "???"
    fps: float | None = None
    steps: int = 1              # the paper predicts the edit in a single iteration
    cfg: float = 1.0
    checkpoint: str = "checkpoints/msq-edit"  # a bundle trained with task=edit


def parse(name: str, overrides: Sequence[str], schema: type[C]) -> C:
    """configs/<name>.yaml + overrides -> `schema`; a missing required key is a ConfigError
    naming it."""
    from omegaconf.errors import MissingMandatoryValue

    try:
        return compose(name, list(overrides), schema)
    except MissingMandatoryValue as err:
        key = getattr(err, "key", None) or str(err).rsplit(":", 1)[-1].strip()
        raise ConfigError(f"{name}: missing {key}= (see configs/{name}.yaml)") from None


def _check_outputs(out: str, video: str | None, num: int = 1) -> list[tuple[Path, Path | None]]:
    path = Path(out)
    if path.suffix.lower() != ".npz":
        raise TaskError(f"out={out}: expected a .npz file name")
    if video is not None and Path(video).suffix.lower() != ".mp4":
        raise TaskError(f"video={video}: expected a .mp4 file name")
    if num == 1:
        return [(path, Path(video) if video else None)]
    vid = Path(video) if video else None
    return [(path.with_name(f"{path.stem}_{i}.npz"),
             vid.with_name(f"{vid.stem}_{i}.mp4") if vid else None) for i in range(num)]


def _load(cfg: SamplingConfig) -> Generator:
    from msq.transformer_io import load_generator

    gen = load_generator(cfg.checkpoint)
    if cfg.text_model is not None:
        gen.text_model = cfg.text_model
    if cfg.text_model is not None or gen.text_model is not None:
        from msq.tasks.common import text_encoder

        text_encoder(gen.text_model)  # a folder that is not a model fails here, before sampling
    return gen


def _write(motion: Motion, out: Path, video: Path | None) -> str:
    if video is not None:
        from msq.skeleton_video import write_video

        write_video(motion.joints, video, motion.fps, title=motion.text)
    motion.save(out)
    return f"{out}" + (f" + {video}" if video else "")


def read_source(path: str, fps: float | None, expected: float) -> Motion:
    """A .npz/.bvh motion resampled (explicitly, said on stdout) to `expected` fps; a file that
    stores no rate needs `fps=`."""
    from msq.io import read_motion

    p = Path(path)
    if p.suffix.lower() == ".npz" and p.is_file() and fps is None:
        with np.load(p, allow_pickle=False) as data:
            if "fps" not in data.files:
                raise TaskError(f"{path} stores no frame rate: the model expects "
                                f"{expected:g} fps; pass fps=RATE (it is then resampled)")
    motion = read_motion(p, fps=fps)
    if abs(motion.fps - expected) > 1e-6:
        print(f"{path}: resampling {motion.fps:g} -> {expected:g} fps (the model's rate)")
        motion = motion.resample(expected)
    return motion


def generate_main(overrides: list[str]) -> None:
    from msq.tasks.generate import generate

    cfg = parse("generate", overrides, GenerateConfig)
    if cfg.num < 1:
        raise TaskError(f"num={cfg.num}: expected at least 1 sample")
    outputs = _check_outputs(cfg.out, cfg.video, cfg.num)
    gen = _load(cfg)
    motions = generate(gen, [cfg.text] * cfg.num, cfg.length, **cfg.sampling())
    for motion, (out, vid) in zip(motions, outputs, strict=True):
        where = _write(motion, out, vid)
        print(f"generate {cfg.text!r}: {motion.num_frames} frames at {motion.fps:g} fps "
              f"({motion.duration:.2f} s) -> {where}")


def control_main(overrides: list[str]) -> None:
    from msq.tasks.control import control

    cfg = parse("control", overrides, ControlConfig)
    ((out, vid),) = _check_outputs(cfg.out, cfg.video)
    path = Path(cfg.trajectory)
    if not path.is_file():
        raise FileNotFoundError(f"trajectory file not found: {path}")
    if path.suffix.lower() != ".npy":
        raise TaskError(f"trajectory={path}: expected a .npy file of (T, 3) pelvis positions")
    traj = np.load(path, allow_pickle=False)
    gen = _load(cfg)
    motion, err = control(gen, traj, cfg.text, length=cfg.length, heading=cfg.heading,
                          root=cfg.root, **cfg.sampling())
    motion.meta["trajectory"] = str(path)
    where = _write(motion, out, vid)
    print(f"control {path.name}: {motion.num_frames} frames, mean pelvis error {err:.1f} cm "
          f"(root={cfg.root}; the tokens alone: "
          f"{motion.meta['generated_pelvis_error_cm']:.1f} cm) -> {where}")


def inpaint_main(overrides: list[str]) -> None:
    from msq.tasks.inpaint import MODES, inpaint

    cfg = parse("inpaint", overrides, InpaintConfig)
    if cfg.mode not in MODES:
        raise TaskError(f"mode={cfg.mode!r}: expected one of {list(MODES)}")
    ((out, vid),) = _check_outputs(cfg.out, cfg.video)
    gen = _load(cfg)
    source = read_source(cfg.source, cfg.fps, gen.tokenizer.fps)
    motion, err = inpaint(gen, source, cfg.mode, text=cfg.text, keep=cfg.keep,
                          **cfg.sampling())
    motion.meta["source"] = cfg.source
    where = _write(motion, out, vid)
    print(f"inpaint {cfg.mode} of {cfg.source}: {motion.num_frames} frames, fixed tokens per "
          f"scale {motion.meta['fixed']}, kept-part error {err:.1f} mm -> {where}")


def edit_main(overrides: list[str]) -> None:
    from msq.tasks.edit import check_edit_bundle, edit

    cfg = parse("edit", overrides, EditConfig)
    ((out, vid),) = _check_outputs(cfg.out, cfg.video)
    gen = _load(cfg)
    check_edit_bundle(gen)
    source = read_source(cfg.source, cfg.fps, gen.tokenizer.fps)
    motion = edit(gen, source, cfg.text, **cfg.sampling())
    motion.meta["source"] = cfg.source
    where = _write(motion, out, vid)
    print(f"edit {cfg.source} with {cfg.text!r}: {motion.num_frames} frames -> {where}")
