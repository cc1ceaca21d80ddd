"""The `msq generate | control | inpaint | edit` verbs: configs/<verb>.yaml typed by the
dataclasses of msq.task_configs, a Motion NPZ (and optionally an MP4) written atomically, and
a one-line summary. Every input is checked before anything is written, so an error leaves no
output."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, TypeVar

from msq.config import compose
from msq.motion import Motion
from msq.task_configs import (
    HEADINGS,
    PELVIS_TOKENS,
    ROOTS,
    ControlConfig,
    EditConfig,
    GenerateConfig,
    InpaintConfig,
    SamplingConfig,
    check_fit,
    check_length,
    check_sampling,
    frame_range,
)

if TYPE_CHECKING:
    from msq.transformer_io import Generator

C = TypeVar("C", bound="SamplingConfig")

__all__ = ["ControlConfig", "EditConfig", "GenerateConfig", "InpaintConfig", "SamplingConfig",
           "control_main", "edit_main", "generate_main", "inpaint_main", "parse", "read_source"]

INPAINT_MODES = ("prefix", "suffix", "inbetween", "upper", "lower")  # msq.tasks.inpaint.MODES


def parse(name: str, overrides: Sequence[str], schema: type[C]) -> C:
    """configs/<name>.yaml + overrides -> `schema`, its sampler settings checked; a missing
    required key is a ConfigError naming it."""
    cfg = compose(name, list(overrides), schema)
    check_sampling(cfg.steps, cfg.temperature, cfg.top_k, cfg.cfg, cfg.precision)
    return cfg


def _check_outputs(out: str, video: str | None, num: int = 1) -> list[tuple[Path, Path | None]]:
    """The output files (one per sample), checked for writing before anything is loaded."""
    from msq_hsi.atomic import check_output

    path = check_output(out, "out", (".npz",))
    vid = check_output(video, "video", (".mp4",)) if video is not None else None
    if num == 1:
        return [(path, vid)]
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


def _cleaned(motion: Motion, cfg: SamplingConfig) -> Motion:
    """`motion` after the foot contact cleanup when `cleanup=true` (its summary printed)."""
    if not cfg.cleanup:
        return motion
    from msq.foot_cleanup import clean_motion, cleanup_config, summary

    motion = clean_motion(motion, config=cleanup_config())
    print(summary(motion.meta["foot_cleanup"]))
    return motion


def _write(motion: Motion, out: Path, video: Path | None) -> str:
    if video is not None:
        from msq.skeleton_video import write_video

        write_video(motion.joints, video, motion.fps, title=motion.text)
    motion.save(out)
    return f"{out}" + (f" + {video}" if video else "")


def read_source(path: str, fps: float | None, checkpoint: str | None = None) -> Motion:
    """A .npz/.bvh/.npy motion, read before the model is loaded; a file that stores no rate
    needs `fps=` (the model's rate, from `checkpoint`'s config, is said in the error)."""
    from msq.io import read_motion
    from msq.tasks.common import TaskError
    from msq_hsi.npz import open_npz

    p = Path(path)
    if fps is not None and not fps > 0:
        raise TaskError(f"fps={fps:g}: expected the source's positive frame rate")
    if p.suffix.lower() == ".npz" and p.is_file() and fps is None:
        try:
            with open_npz(p, "a Motion NPZ") as data:
                stores_rate = "fps" in data.files
        except ValueError:
            stores_rate = True  # read_motion says what is wrong with the file
        if not stores_rate:
            rate = _bundle_fps(checkpoint) if checkpoint else None
            expects = f": the model expects {rate:g} fps" if rate else ""
            raise TaskError(f"{path} stores no frame rate{expects}; pass fps=RATE (it is then "
                            "resampled)")
    return read_motion(p, fps=fps)


def _bundle_fps(checkpoint: str) -> float | None:
    import json

    from msq_hsi.paths import checkpoint_path

    try:
        config = json.loads((checkpoint_path(checkpoint) / "tokenizer" / "config.json")
                            .read_text())["config"]
        return float(config["fps"]) if config.get("fps") else 20.0 if config.get(
            "representation", "h3d263") == "h3d263" else 30.0
    except (OSError, ValueError, KeyError, TypeError):
        return None


def at_model_rate(motion: Motion, path: str, expected: float) -> Motion:
    """`motion` resampled (explicitly, said on stdout) to the model's `expected` fps."""
    if abs(motion.fps - expected) > 1e-6:
        print(f"{path}: resampling {motion.fps:g} -> {expected:g} fps (the model's rate)")
        motion = motion.resample(expected)
    return motion


def generate_main(overrides: list[str]) -> None:
    from msq.tasks.common import TaskError

    cfg = parse("generate", overrides, GenerateConfig)
    if cfg.num < 1:
        raise TaskError(f"num={cfg.num}: expected at least 1 sample")
    if not cfg.text.strip():
        raise TaskError("text is empty: describe the motion, e.g. text=\"a person walks\"")
    try:
        check_fit(cfg.foot_fit_iters, name="foot_fit_iters")
    except ValueError as err:
        raise TaskError(str(err)) from None
    check_length(cfg.length, cfg.checkpoint)
    outputs = _check_outputs(cfg.out, cfg.video, cfg.num)
    from msq.tasks.generate import generate

    gen = _load(cfg)
    motions = generate(gen, [cfg.text] * cfg.num, cfg.length, foot_fit_iters=cfg.foot_fit_iters,
                       **cfg.sampling())
    for motion, (out, vid) in zip(motions, outputs, strict=True):
        where = _write(_cleaned(motion, cfg), out, vid)
        print(f"generate {cfg.text!r}: {motion.num_frames} frames at {motion.fps:g} fps "
              f"({motion.duration:.2f} s) -> {where}")


def control_main(overrides: list[str]) -> None:
    from msq.tasks.common import TaskError
    from msq_hsi.npz import load_npy

    cfg = parse("control", overrides, ControlConfig)
    for key, allowed in (("heading", HEADINGS), ("root", ROOTS),
                         ("pelvis_tokens", PELVIS_TOKENS)):
        if getattr(cfg, key) not in allowed:
            raise TaskError(f"{key}={getattr(cfg, key)!r}: expected one of {list(allowed)}")
    try:
        check_fit(cfg.fit_iters)
        check_fit(cfg.foot_fit_iters, name="foot_fit_iters")
    except ValueError as err:
        raise TaskError(str(err)) from None
    check_length(cfg.length, cfg.checkpoint)
    ((out, vid),) = _check_outputs(cfg.out, cfg.video)
    path = Path(cfg.trajectory)
    if not path.is_file():
        raise FileNotFoundError(f"trajectory file not found: {path}")
    if path.suffix.lower() != ".npy":
        raise TaskError(f"trajectory={path}: expected a .npy file of (T, 3) pelvis positions")
    traj = load_npy(path, "a .npy file of (T, 3) pelvis positions (metres, z-up)")
    if traj.ndim != 2 or traj.shape[1:] != (3,):
        raise TaskError(f"trajectory={path}: expected a (T, 3) array of pelvis positions "
                        f"(metres, z-up), got shape {traj.shape}")
    if cfg.length is not None and cfg.length < len(traj):
        raise TaskError(f"length={cfg.length} is shorter than the trajectory ({len(traj)} "
                        "frames)")
    from msq.tasks.control import check_trajectory

    # speed, jumps and units are refused before the model loads (the file's rate is the model's)
    check_trajectory(traj, _bundle_fps(cfg.checkpoint) or 20.0, f"trajectory={path}")
    found = frame_range(cfg.checkpoint)
    if cfg.length is None and found and not found[0] <= len(traj) <= found[1]:
        raise TaskError(f"trajectory length={len(traj)} frames: the model supports "
                        f"{found[0]}..{found[1]} frames ({cfg.checkpoint})")
    from msq.tasks.control import control

    gen = _load(cfg)
    motion, err = control(gen, traj, cfg.text, length=cfg.length, heading=cfg.heading,
                          root=cfg.root, pelvis_tokens=cfg.pelvis_tokens,
                          fit_iters=cfg.fit_iters, foot_fit_iters=cfg.foot_fit_iters,
                          **cfg.sampling())
    motion.meta["trajectory"] = str(path)
    where = _write(_cleaned(motion, cfg), out, vid)
    print(f"control {path.name}: {motion.num_frames} frames, mean pelvis error {err:.1f} cm "
          f"(root={cfg.root}; the tokens alone: "
          f"{motion.meta['tokens_pelvis_error_cm']:.1f} cm) -> {where}")


def inpaint_main(overrides: list[str]) -> None:
    from msq.tasks.common import TaskError

    cfg = parse("inpaint", overrides, InpaintConfig)
    if cfg.mode not in INPAINT_MODES:
        raise TaskError(f"mode={cfg.mode!r}: expected one of {list(INPAINT_MODES)}")
    if cfg.keep is not None and not 0 < cfg.keep < 1:
        raise TaskError(f"keep={cfg.keep:g}: expected the fraction of frames kept, between 0 "
                        "and 1 (null = 0.3)")
    try:
        check_fit(cfg.fit_iters, cfg.fit_reg)
    except ValueError as err:
        raise TaskError(str(err)) from None
    ((out, vid),) = _check_outputs(cfg.out, cfg.video)
    source = read_source(cfg.source, cfg.fps, cfg.checkpoint)
    from msq.tasks.inpaint import inpaint

    gen = _load(cfg)
    source = at_model_rate(source, cfg.source, gen.tokenizer.fps)
    motion, err = inpaint(gen, source, cfg.mode, text=cfg.text, keep=cfg.keep,
                          fit_iters=cfg.fit_iters, fit_reg=cfg.fit_reg, fit_feet=cfg.fit_feet,
                          **cfg.sampling())
    motion.meta["source"] = cfg.source
    cleaned = _cleaned(motion, cfg)
    after = ""
    if cfg.cleanup:  # the cleanup may move planted feet inside the kept part too: say by how much
        from msq.tasks.inpaint import kept_part_change

        moved = kept_part_change(motion, cleaned, cfg.mode, cfg.keep)
        cleaned.meta["kept_change_by_cleanup_mm"] = moved
        after = f" ({moved:.1f} mm more after the foot cleanup)"
    where = _write(cleaned, out, vid)
    print(f"inpaint {cfg.mode} of {cfg.source}: {motion.num_frames} frames, fixed tokens per "
          f"scale {motion.meta['fixed']}, kept-part error {err:.1f} mm{after}; the tokens "
          f"alone {motion.meta['tokens_kept_error_mm']:.1f} mm (as sampled "
          f"{motion.meta['sampled_kept_error_mm']:.1f}, the tokenizer's own "
          f"{motion.meta['tokenizer_kept_error_mm']:.1f}) -> {where}")


def edit_main(overrides: list[str]) -> None:
    from msq.tasks.common import TaskError

    cfg = parse("edit", overrides, EditConfig)
    if not 0.0 < cfg.remask <= 1.0:
        raise TaskError(f"remask={cfg.remask:g}: expected the fraction of the source's tokens "
                        "to redraw, in (0, 1] (1 = predict every token)")
    if not cfg.text.strip():
        raise TaskError("text is empty: say how to change the motion, e.g. text=\"walk faster\"")
    ((out, vid),) = _check_outputs(cfg.out, cfg.video)
    source = read_source(cfg.source, cfg.fps, cfg.checkpoint)
    from msq.tasks.edit import check_edit_bundle, edit

    gen = _load(cfg)
    check_edit_bundle(gen)
    source = at_model_rate(source, cfg.source, gen.tokenizer.fps)
    motion = edit(gen, source, cfg.text, remask=cfg.remask, residual=cfg.residual,
                  **cfg.sampling())
    motion.meta["source"] = cfg.source
    where = _write(_cleaned(motion, cfg), out, vid)
    print(f"edit {cfg.source} with {cfg.text!r}: {motion.num_frames} frames -> {where}")
