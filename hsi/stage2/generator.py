"""The `scene` generator: stage 1's map -> affordance tokens -> stage 2 -> decode -> scene.

    job.condition (a `SceneMap`: the crop's points and map, crop frame)
      -> the points in the plan's start frame (`hsi.stage2.frames.start_frame`: the first
         planned pelvis position and facing; the frame stage 2 was trained in)
      -> the bundle's `scene` extra (`affordance.tokens.AffordanceTokens`): 128 tokens
      -> the masked transformer with [text | scene] condition tokens
      -> the canonical motion placed at the start pose (`hsi.generators.place_at`)

Options (`job.options`): checkpoint (default checkpoints/msq-hsi), steps, cfg, temperature,
top_k, precision, root, pelvis_tokens, foot_fit_iters (follow=plan), redraw_rounds as
`control`, and
    follow  "none" (default): the motion goes where the tokens take it, for the plan's length
            "plan": the planned pelvis path as fixed scale-1 tokens (`msq.tasks.control`) with
            the scene tokens beside the text; `root` as in `control`
    guide   what classifier-free guidance (`cfg`) amplifies: "all" (default: both conditions
            against none), "scene" (against the text alone), "text" (against the scene
            alone); stage 2
            drops each condition separately in training, so each reference pass is one it knows
A "free" instruction (an action the scene model was not trained for) is generated from the
text alone (the scene tokens dropped, the model's text-only mode), at the length the bundle's
estimator predicts, and flagged in each motion's meta (`fallback`).
"""

from __future__ import annotations

from functools import lru_cache
from typing import TYPE_CHECKING, Any

import numpy as np

from hsi.generators import (
    GeneratorError,
    bundle_folder,
    bundle_timing,
    foot_fit_iters,
    load_bundle,
    place_at,
)
from hsi.generators import sampling as sampling_options
from hsi.registry import register

if TYPE_CHECKING:
    from hsi.plugin_types import GenerationJob, SceneMap
    from msq.motion import Motion
    from msq.transformer import Condition
    from msq.transformer_io import Generator

DEFAULT_CHECKPOINT = "checkpoints/msq-hsi"
FOLLOW = ("none", "plan")
GUIDE = {"all": (), "scene": ("text", "word"), "text": ("scene",)}   # the reference keeps
DEFAULT_GUIDE = "all"
TASK = "hsi"


def scene_bundle(options: dict[str, Any]) -> Generator:
    """The stage-2 bundle of `options["checkpoint"]`, refused when it is not one (no scene
    encoder, another task, a tokenizer other than the one it was trained on). Loaded and
    checked once per process and folder: the check hashes the tokenizer's weights."""
    return _checked(str(bundle_folder(options, DEFAULT_CHECKPOINT)))


@lru_cache(maxsize=4)
def _checked(folder: str) -> Generator:
    import affordance.tokens  # noqa: F401  (registers the scene encoder's module kind)

    gen = load_bundle({"checkpoint": folder})
    if gen.meta.get("task") != TASK or "scene" not in gen.extras:
        raise GeneratorError(f"checkpoint={folder}: a {gen.meta.get('task', '?')!r} bundle "
                             f"without a scene encoder; generator=scene needs a stage-2 bundle "
                             f"(task {TASK!r}, from python -m hsi.stage2.train)")
    _check_tokenizer(gen, folder)
    return gen


def _check_tokenizer(gen: Generator, folder: Any) -> None:
    """The bundle's tokenizer is the one its transformer was trained on (a swapped tokenizer/
    folder would decode the tokens into another motion)."""
    from hsi.stage2.train import tokenizer_id

    want = gen.meta.get("tokenizer")
    have = tokenizer_id(gen.tokenizer)
    if not want:
        raise GeneratorError(f"checkpoint={folder}: the bundle does not say which tokenizer it "
                             "was trained on (meta.tokenizer); retrain it with "
                             "python -m hsi.stage2.train")

    def name(t: dict) -> str:
        return f"{t['representation']} at {t['fps']:g} fps, weights {t['digest']}"

    if want != have:
        raise GeneratorError(f"checkpoint={folder}: the transformer was trained for the tokenizer "
                             f"{name(want)}, but the bundle holds {name(have)}")


def check_crop(cond: SceneMap, said: Any, crop_size: float | None = None) -> None:
    """The crop holds points of the target instance (else stage 2 has nothing to go to)."""
    if said.target_id is None:
        return
    inst = np.asarray(cond.points.instance)
    if not (inst == said.target_id).any():
        raise GeneratorError(f"the scene crop holds no point of the target (instance "
                             f"{said.target_id}, {said.target_label!r}): the planned path's "
                             f"{crop_size or 4:g} m square misses it; move start= closer or pass "
                             "a larger crop_size=")


def scene_tokens(gen: Generator, cond: SceneMap, frame: np.ndarray, num: int) -> Condition:
    """`num` copies of the scene condition: the map's crop points in `frame` (a scene -> start
    frame matrix) through the bundle's scene encoder."""
    import torch

    from affordance.geometry import Geometry
    from msq.transformer import Condition
    from scenes.crop import apply_transform

    xyz = np.asarray(cond.points.xyz, np.float32)
    to_start = frame @ np.linalg.inv(cond.matrix)
    geo = Geometry.of(xyz)  # index sets: unchanged by the rigid move to the start frame
    with torch.inference_mode():
        tokens = gen.extras["scene"](torch.from_numpy(apply_transform(to_start, xyz))[None],
                                     torch.from_numpy(np.asarray(cond.points.rgb, np.float32))
                                     [None],
                                     torch.from_numpy(np.asarray(cond.map, np.float32))[None],
                                     geo.tensors())
    return Condition(scene=tokens.expand(num, -1, -1).clone())


@register("generator", "scene")
def scene(job: GenerationJob) -> list[Motion]:
    """`job.samples` motions in the scene (module docstring)."""
    from hsi.stage2.frames import start_frame
    from msq.tasks import generate
    from msq.tasks.common import max_frames

    follow = job.options.get("follow") or "none"
    if follow not in FOLLOW:
        raise GeneratorError(f"follow={follow!r}: expected one of {list(FOLLOW)}")
    guide = job.options.get("guide") or DEFAULT_GUIDE
    if guide not in GUIDE:
        raise GeneratorError(f"guide={guide!r}: expected one of {list(GUIDE)}")
    gen = scene_bundle(job.options)
    plan, said = job.plan, job.grounding
    if plan is None:
        raise GeneratorError("generator=scene needs a plan (its start pose and length)")
    if job.condition is None:
        raise GeneratorError("generator=scene needs a scene condition: affordance=model (stage "
                             "1) or affordance=oracle, not affordance=none")
    if abs(plan.fps - gen.tokenizer.fps) > 1e-6:
        raise GeneratorError(f"the plan is at {plan.fps:g} fps but the bundle at "
                             f"{gen.tokenizer.fps:g}")
    if said.action != "free":
        check_crop(job.condition, said, job.crop.size if job.crop is not None else None)
    xy, yaw = np.asarray(plan.pelvis[0, :2], np.float64), float(plan.yaw[0])
    cond = scene_tokens(gen, job.condition, start_frame(xy, yaw), job.samples)
    cond.guide_keep = GUIDE[guide]
    opts = sampling_options(job.options)
    rounds = int(job.options.get("redraw_rounds", 1))
    meta: dict[str, Any] = {"generator": "scene", "follow": follow, "guide": guide,
                            "scene_source": job.condition.source}
    if said.action == "free":
        cond.scene_mask = cond.scene.new_zeros(cond.scene.shape[:2], dtype=bool)
        cond.guide_keep = ()
        meta.update(follow="none", guide="all",
                    fallback="text only: the scene model knows walk to, sit on, stand up from "
                    "and lie on; this instruction is none of them")
        lengths = None
    elif follow == "plan":
        from msq.tasks.control import control_batch

        motions = control_batch(gen, plan.pelvis, said.motion_text, num=job.samples,
                                seed=job.seed, heading=plan.yaw,
                                root=job.options.get("root", "trajectory"),
                                pelvis_tokens=job.options.get("pelvis_tokens", "fit"),
                                foot_fit_iters=foot_fit_iters(job.options),
                                redraw_frames=job.frame_hook, redraw_rounds=rounds,
                                condition=cond, **opts)
        return [m.copy(meta=dict(m.meta, **meta)) for m in motions]
    else:
        longest, shortest = max_frames(gen), 2 * gen.tokenizer.downsample
        if not shortest <= plan.frames <= longest:
            fps = gen.tokenizer.fps
            raise GeneratorError(f"the plan is {plan.frames} frames ({plan.frames / fps:.1f} s) "
                                 f"but the scene model makes {shortest}-{longest} frames "
                                 f"({shortest / fps:.1f}-{longest / fps:.1f} s) at {fps:g} fps")
        lengths = [plan.frames] * job.samples
    motions = generate(gen, [said.motion_text] * job.samples, lengths, seed=job.seed,
                       condition=cond, redraw_frames=job.frame_hook, redraw_rounds=rounds,
                       **opts)
    return [m.copy(joints=place_at(m.joints, xy, yaw), meta=dict(m.meta, **meta))
            for m in motions]


scene.frame_rate = lambda options: bundle_timing(options, DEFAULT_CHECKPOINT)  # type: ignore
