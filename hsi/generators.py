"""Built-in `generator` plugins: "control", the planner's pelvis path through MSQ trajectory
control (training-free: the text-to-motion bundle, no scene model).

control: the plan's pelvis track `(T, 3)` and facing `(T,)` (scene frame, the bundle's frame
rate) become the fixed pelvis-scale tokens of `msq.tasks.control.control_batch` (heading = the
plan's facing; `root=trajectory` by default writes the asked ground path and heading back after
decoding), conditioned on the grounding's `motion_text`; `job.samples` motions are drawn in one
batch. A "free" grounding (no scene action) is text-to-motion (`msq.tasks.generate`) at the
length the bundle's estimator predicts, placed at the plan's start pose: the first frame's
pelvis over the start point, facing the start yaw, on the floor (h3d263 motions start on it).

Options (`job.options`): checkpoint (the bundle folder), steps, cfg, temperature, top_k,
precision, root ("trajectory" | "tokens" | "generated"), pelvis_tokens ("fit" | "encode"),
foot_fit_iters (foot-fit steps of the samples along the plan, `msq.tasks.foot_fit`; 0 = the
tokens as sampled; a "free" grounding's text-to-motion keeps its tokens as sampled),
redraw_rounds. Bundles are loaded once per process and folder.
"""

from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hsi.registry import register
from msq_hsi.paths import checkpoint_path

if TYPE_CHECKING:
    from hsi.plugin_types import GenerationJob
    from msq.motion import Motion
    from msq.transformer_io import Generator

DEFAULT_CHECKPOINT = "checkpoints/msq-t2m"


class GeneratorError(ValueError):
    """A generator that cannot run: no bundle, a bundle of the wrong kind, a bad option."""


def bundle_folder(options: dict[str, Any], default: str = DEFAULT_CHECKPOINT) -> Path:
    """The bundle folder `options["checkpoint"]` names (None: the generator's `default`),
    checked to hold a generator bundle."""
    folder = checkpoint_path(options.get("checkpoint") or default)
    if not (folder / "config.json").is_file():
        raise GeneratorError(f"checkpoint={folder}: no generator bundle there (a folder with "
                             "config.json, model.safetensors and tokenizer/); train one with "
                             "msq train-transformer, or pass checkpoint=DIR")
    # another model's folder (a tokenizer, the affordance model) is named as such here, before
    # bundle_timing reads tokenizer/config.json and fails with a bare "[Errno 2]"
    try:
        kind = json.loads((folder / "config.json").read_text()).get("format")
    except (OSError, ValueError, AttributeError):
        raise GeneratorError(f"checkpoint={folder}: {folder / 'config.json'} is not a readable "
                             "JSON object; expected a generator bundle") from None
    if kind != "msq-generator":
        raise GeneratorError(f"checkpoint={folder}: this folder is {kind!r}, not a generator "
                             "bundle (\"msq-generator\": config.json, model.safetensors and "
                             "tokenizer/, from msq train-transformer)")
    if not (folder / "tokenizer" / "config.json").is_file():
        raise GeneratorError(f"checkpoint={folder}: the bundle has no tokenizer/config.json "
                             "(a generator bundle holds its tokenizer in tokenizer/)")
    return folder


@lru_cache(maxsize=4)
def _load(folder: str) -> Generator:
    from msq.transformer_io import load_generator

    return load_generator(folder)


def load_bundle(options: dict[str, Any], default: str = DEFAULT_CHECKPOINT) -> Generator:
    """The generator bundle named by `options["checkpoint"]` (cached per folder)."""
    return _load(str(bundle_folder(options, default)))


def bundle_timing(options: dict[str, Any], default: str = DEFAULT_CHECKPOINT
                  ) -> tuple[float, float]:
    """(frame rate, longest window in seconds) of the bundle, read from its config files
    without loading any weights (the planner needs them before generation)."""
    folder = bundle_folder(options, default)
    cfg = json.loads((folder / "config.json").read_text())
    tok = json.loads((folder / "tokenizer" / "config.json").read_text())
    fps = float(tok["config"].get("fps") or 20.0)
    steps = int(cfg["transformer"].get("max_steps", 64))
    frames = steps * int(tok.get("scale_preset", {}).get("downsample", 4))
    if cfg.get("meta", {}).get("max_frames"):
        frames = min(frames, int(cfg["meta"]["max_frames"]))
    return fps, frames / fps


def sampling(options: dict[str, Any]) -> dict[str, Any]:
    return {"steps": int(options.get("steps", 5)), "cfg_scale": float(options.get("cfg", 4.0)),
            "temperature": float(options.get("temperature", 1.0)),
            "top_k": options.get("top_k"), "precision": options.get("precision", "fp32")}


def foot_fit_iters(options: dict[str, Any]) -> Any:
    """The foot-fit steps of the samples along a planned path (`control_batch`; text-only
    generation keeps its tokens as sampled, as `msq generate` does by default)."""
    from msq.task_configs import FOOT_FIT_ITERS

    return options.get("foot_fit_iters", FOOT_FIT_ITERS)  # control_batch checks it


def place_at(joints: np.ndarray, xy: np.ndarray, yaw: float) -> np.ndarray:
    """Joints `(T, 22, 3)` of a canonical motion (first pelvis at the origin, facing +y) turned
    by `yaw` about +z and moved so the first pelvis is over `xy`."""
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    j = np.asarray(joints, np.float64)
    j = (j - np.array([j[0, 0, 0], j[0, 0, 1], 0.0])) @ rot.T
    return (j + np.array([xy[0], xy[1], 0.0])).astype(np.float32)


def _free(gen: Generator, job: GenerationJob) -> list[Motion]:
    from msq.tasks import generate

    motions = generate(gen, [job.grounding.motion_text] * job.samples, seed=job.seed,
                       redraw_frames=job.frame_hook,
                       redraw_rounds=int(job.options.get("redraw_rounds", 1)),
                       **sampling(job.options))
    plan = job.plan
    return [m.copy(joints=place_at(m.joints, plan.start_xy, plan.start_yaw),
                   meta=dict(m.meta, generator="control", mode="text only, placed at the start"))
            for m in motions]


@register("generator", "control")
def control(job: GenerationJob) -> list[Motion]:
    """`job.samples` motions along the plan (module docstring)."""
    from msq.tasks.control import control_batch

    gen = load_bundle(job.options)
    if job.grounding.action == "free" or job.plan is None:
        return _free(gen, job)
    plan = job.plan
    fps = gen.tokenizer.fps
    if abs(plan.fps - fps) > 1e-6:
        raise GeneratorError(f"the plan is at {plan.fps:g} fps but the bundle at {fps:g}")
    motions = control_batch(gen, plan.pelvis, job.grounding.motion_text, num=job.samples,
                            seed=job.seed, heading=plan.yaw,
                            root=job.options.get("root", "trajectory"),
                            pelvis_tokens=job.options.get("pelvis_tokens", "fit"),
                            foot_fit_iters=foot_fit_iters(job.options),
                            redraw_frames=job.frame_hook,
                            redraw_rounds=int(job.options.get("redraw_rounds", 1)),
                            **sampling(job.options))
    return [m.copy(meta=dict(m.meta, generator="control")) for m in motions]


control.frame_rate = bundle_timing  # type: ignore[attr-defined]
