"""The scene pipeline: a scene and a sentence in, motion in that scene and its scores out.

    scene   = load_scene(cfg)                         # scene_loader plugin (registry dispatch)
    said    = ground(scene, cfg.text)                 # action, target instance, why
    plan    = make_plan(scene, said, cfg)             # planner plugin: start, approach, path
    crop    = make_crop(scene, plan, cfg)             # afford-motion's 4 m square, 8192 points
    cond    = scene_condition(crop, said, cfg)        # stage 1: the affordance map (or none)
    drawn   = generate(scene, said, plan, crop, cond, cfg, hooks)   # generator plugin + hooks
    drawn   = finish(drawn, hooks, job)               # post-processing hooks (footclean)
    scored  = score(drawn, ...)                       # scorer plugin, in the scene frame
    chosen  = select(scored, hooks)                   # rerank and friends
    -> Result (motions at cfg.fps in the scene frame, scores, every stage's decision and time)

Each arrow is one function below with typed inputs and outputs, so `hsi evaluate` can run the
same spine over a benchmark and a plugin replaces one arrow. `Result.save(out)` writes the
exports (exporter plugins), scores.json and summary.md / summary.json; `hsi.generate_cmd` is
the `hsi generate` verb around it. From Python:

    from hsi.pipeline import generate_in_scene
    result = generate_in_scene("demo:living_room", "sit on the sofa", seed=0)
    result.save("outputs/sofa")
"""

from __future__ import annotations

import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hsi.grounding import ground
from hsi.plugin_types import Candidate, GenerationJob, Grounding, Plan, SceneCrop
from hsi.plugins import get
from hsi.plugins import load_scene as registry_load_scene
from msq.task_configs import FOOT_FIT_ITERS

if TYPE_CHECKING:
    from msq.motion import Motion
    from scenes.scene import Scene



class PipelineError(ValueError):
    """A request the pipeline cannot serve (bad settings, no target points in the sample)."""


@dataclass
class PipelineConfig:
    """One request (the `hsi generate` keys; configs/generate_scene.yaml explains each)."""

    scene: str = "demo:living_room"
    text: str = "sit on the sofa"
    loader: str = "auto"
    target: int | None = None
    start: list[float] | None = None
    num: int = 1
    seed: int = 0
    generator: str = "control"
    planner: str = "astar"
    hooks: list[str] = field(default_factory=list)
    affordance: str = "model"
    affordance_checkpoint: str = "checkpoints/affordance"  # the stage-1 model (affordance=model)
    affordance_motion: str | None = None  # the motion whose map affordance=oracle uses
    scorer: str = "proxy"
    points: int = 8192
    crop_size: float = 4.0
    crop_points: int = 8192
    fps: float = 30.0
    checkpoint: str | None = None     # the generator bundle; None = the generator's own
    follow: str = "none"              # generator=scene: "plan" fixes the planned pelvis path
    guide: str | None = None          # generator=scene: what cfg amplifies: all | scene | text
    #                                   (None = the generator's own: all)
    steps: int = 5
    cfg: float = 4.0
    temperature: float = 1.0
    top_k: int | None = None
    precision: str = "fp32"
    root: str = "trajectory"
    pelvis_tokens: str = "fit"
    foot_fit_iters: int = FOOT_FIT_ITERS  # foot-fit steps (msq.tasks.foot_fit); 0 = as sampled
    planner_options: dict[str, Any] = field(default_factory=dict)
    hook_options: dict[str, dict[str, Any]] = field(default_factory=dict)
    scene_options: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.text, str) or not self.text.strip():
            raise PipelineError("text= is empty: say what the person should do, e.g. "
                                "text=\"sit on the sofa\"")
        if int(self.num) < 1:
            raise PipelineError(f"num={self.num}: expected at least 1 motion")
        for key in ("fps", "points", "crop_points", "crop_size"):
            if not getattr(self, key) > 0:  # NaN too
                raise PipelineError(f"{key}={getattr(self, key)}: expected a positive number")
        from hsi.scene_condition import SOURCES

        if self.affordance not in SOURCES:
            raise PipelineError(f"affordance={self.affordance!r}: expected one of "
                                f"{list(SOURCES)}")
        if self.start is not None and (len(self.start) != 2 or not np.isfinite(
                np.asarray(self.start, dtype=np.float64)).all()):
            raise PipelineError(f"start={self.start}: expected [x, y] in metres")
        from msq.task_configs import PELVIS_TOKENS, ROOTS

        for key, allowed in (("root", ROOTS), ("pelvis_tokens", PELVIS_TOKENS)):
            if getattr(self, key) not in allowed:
                raise PipelineError(f"{key}={getattr(self, key)!r}: expected one of "
                                    f"{list(allowed)}")
        if self.follow not in ("none", "plan"):
            raise PipelineError(f"follow={self.follow!r}: expected one of ['none', 'plan']")
        if self.guide not in (None, "all", "scene", "text"):
            raise PipelineError(f"guide={self.guide!r}: expected one of ['all', 'scene', "
                                "'text']")
        if self.target is not None and self.target < 0:
            raise PipelineError(f"target={self.target}: expected an instance id (>= 0)")
        from msq.task_configs import check_fit, check_sampling

        try:
            check_sampling(self.steps, self.temperature, self.top_k, self.cfg, self.precision)
            check_fit(self.foot_fit_iters, name="foot_fit_iters")
        except ValueError as err:
            raise PipelineError(str(err)) from None

    def generation_options(self) -> dict[str, Any]:
        return {"checkpoint": self.checkpoint, "follow": self.follow, "guide": self.guide,
                "steps": self.steps,
                "cfg": self.cfg,
                "temperature": self.temperature, "top_k": self.top_k,
                "precision": self.precision, "root": self.root,
                "pelvis_tokens": self.pelvis_tokens, "foot_fit_iters": self.foot_fit_iters}


@dataclass
class Result:
    """What a request made: the chosen motions (scene frame, `fps`) with their scores, every
    candidate drawn, and what each stage decided and how long it took (seconds)."""

    config: PipelineConfig
    scene: Scene
    grounding: Grounding
    plan: Plan
    crop: SceneCrop
    motions: list[Motion]
    scores: list[dict[str, float]]
    candidates: list[Candidate]
    hooks: dict[str, dict[str, Any]]
    timings: dict[str, float]
    condition: Any = None

    def summary(self) -> dict[str, Any]:
        from hsi.generate_report import summary

        return summary(self)

    def save(self, out: str | Path, render: bool = False) -> dict[str, Any]:
        """Write exports, scores.json, summary.md / summary.json (and, with `render`, an MP4
        and a contact sheet of the first motion) into `out`; returns the written summary."""
        from hsi.generate_report import save

        return save(self, Path(out), render=render)


class StageTimer:
    """Wall time per named stage (`with timer("plan"): ...`)."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}

    @contextmanager
    def __call__(self, name: str) -> Iterator[None]:
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - t0


# -- the arrows -------------------------------------------------------------------------------
def load_scene(cfg: PipelineConfig) -> Scene:
    """The scene through the registry (`loader`: a scene_loader plugin, or "auto")."""
    return registry_load_scene(cfg.scene, cfg.loader, **cfg.scene_options)


def make_plan(scene: Scene, said: Grounding, cfg: PipelineConfig) -> Plan:
    """The planner plugin's plan at the generator's frame rate, within its window."""
    generator = get("generator", cfg.generator)
    timing = getattr(generator, "frame_rate", None)
    fps, window = timing(cfg.generation_options()) if timing else (20.0, None)
    planner = get("planner", cfg.planner)
    options = {"max_seconds": window, **cfg.planner_options}
    start = None if cfg.start is None else np.asarray(cfg.start, dtype=np.float64)
    return planner(scene, said, start_xy=start, fps=fps, seed=cfg.seed, **options)


def make_crop(scene: Scene, plan: Plan, cfg: PipelineConfig) -> SceneCrop:
    """afford-motion's crop around the planned pelvis path (`scenes.crop.crop_scene`)."""
    import warnings

    from scenes.crop import CropWarning, crop_scene

    with warnings.catch_warnings():  # a plan wider than the crop: recorded, not printed
        warnings.simplefilter("ignore", CropWarning)
        points, matrix = crop_scene(scene, plan.pelvis[:, :2], size=cfg.crop_size,
                                    num_points=cfg.crop_points, seed=cfg.seed)
    return SceneCrop(points, matrix, cfg.crop_size)


def scene_condition(crop: SceneCrop, said: Grounding, cfg: PipelineConfig) -> Any:
    """The scene condition for the generator (`hsi.scene_condition`): None for
    affordance=none, else stage 1's `SceneMap` on the crop (model or oracle)."""
    from hsi.scene_condition import scene_condition as condition

    return condition(crop, said, cfg.affordance, cfg.affordance_checkpoint,
                     cfg.affordance_motion, cfg.seed)


def make_hooks(cfg: PipelineConfig) -> list[Any]:
    """One hook object per named sampler_hook plugin (options from `hook_options`)."""
    hooks = []
    for name in cfg.hooks:
        options = dict(cfg.hook_options.get(name, {}))
        try:
            hooks.append(get("sampler_hook", name)(**options))
        except TypeError as err:  # an option the hook does not take
            raise PipelineError(f"hook_options={{{name}: {options}}}: the {name} hook does not "
                                f"take these options ({err})") from None
    return hooks


def _frame_hooks(hooks: Sequence[Any], job: GenerationJob) -> Any:
    """The hooks' frame-level redraw callbacks, merged (a frame flagged by any is redrawn)."""
    found = [h for h in (hook.frame_hook(job) for hook in hooks) if h is not None]
    if not found:
        return None
    if len(found) == 1:
        return found[0]

    def merged(motions: list[Motion], round_: int) -> list[np.ndarray | None] | None:
        asked = [h(motions, round_) for h in found]
        if all(a is None for a in asked):
            return None
        out = []
        for b in range(len(motions)):
            masks = [a[b] for a in asked if a is not None and a[b] is not None]
            out.append(np.logical_or.reduce(masks) if masks else None)
        return out

    return merged


def generate(scene: Scene, said: Grounding, plan: Plan, crop: SceneCrop, condition: Any,
             cfg: PipelineConfig, hooks: Sequence[Any], points: Any,
             target_mask: np.ndarray | None) -> tuple[GenerationJob, list[Motion]]:
    """The generator plugin's motions for this request (as many as the hooks ask for)."""
    samples = int(cfg.num)
    for hook in hooks:
        samples = max(samples, int(hook.samples(cfg.num)))
    job = GenerationJob(scene, said, plan, crop, condition, points, target_mask, int(cfg.num),
                        samples, cfg.seed, cfg.generation_options())
    job.frame_hook = _frame_hooks(hooks, job)
    drawn = get("generator", cfg.generator)(job)
    if len(drawn) != samples:
        raise PipelineError(f"generator {cfg.generator!r} returned {len(drawn)} motions, "
                            f"asked for {samples}")
    return job, drawn


def finish(motions: list[Motion], hooks: Sequence[Any], job: GenerationJob) -> list[Motion]:
    """The drawn motions (scene frame, cfg.fps) after each hook's optional `finish` step, in
    order (footclean: foot contact cleanup against the scene's surfaces)."""
    for hook in hooks:
        step = getattr(hook, "finish", None)
        if step is not None:
            motions = list(step(motions, job))
            if len(motions) != job.samples:
                raise PipelineError(f"hook {hook.name!r} returned {len(motions)} motions from "
                                    f"finish, expected {job.samples}")
    return motions


def score(motions: Sequence[Motion], scene: Scene, said: Grounding, points: Any,
          target_mask: np.ndarray | None, cfg: PipelineConfig) -> list[Candidate]:
    """Every drawn motion scored in the scene frame by the scorer plugin."""
    scorer = get("scorer", cfg.scorer)
    action = said.action if said.action != "free" else ""
    out = []
    for k, motion in enumerate(motions):
        figures = scorer(motion, points, target_mask, action, scene=scene, fps=motion.fps)
        out.append(Candidate(motion, k, {k2: float(v) for k2, v in figures.items()}))
    return out


def select(candidates: list[Candidate], hooks: Sequence[Any], job: GenerationJob
           ) -> list[Candidate]:
    """The candidates the hooks keep (each hook chooses among what the previous kept)."""
    kept = list(candidates)
    for hook in hooks:
        order = hook.select(kept, job)
        kept = [kept[i] for i in order]
    return kept[: job.num]


def scene_points(scene: Scene, said: Grounding, cfg: PipelineConfig
                 ) -> tuple[Any, np.ndarray | None]:
    """The scene sample scoring uses (`points` over the whole scene, seeded) and the target's
    mask in it; a target with no point in the sample is an error (raise points=)."""
    points = scene.points(cfg.points, seed=cfg.seed)
    if said.target_id is None:
        return points, None
    mask = points.instance == said.target_id
    if not mask.any():
        raise PipelineError(f"the target {said.target_label} ({said.target_id}) got no point "
                            f"among the {cfg.points} scene points sampled; raise points=")
    return points, mask


# -- the spine --------------------------------------------------------------------------------
def run(cfg: PipelineConfig, scene: Scene | None = None) -> Result:
    """The whole request (module docstring); `scene` skips loading (a Scene already in hand)."""
    timer = StageTimer()
    with timer("load scene"):
        scene = scene if scene is not None else load_scene(cfg)
    with timer("ground"):
        said = ground(scene, cfg.text, cfg.target)
    with timer("plan"):
        plan = make_plan(scene, said, cfg)
    with timer("crop"):
        crop = make_crop(scene, plan, cfg)
        points, target_mask = scene_points(scene, said, cfg)
    with timer("condition"):
        condition = scene_condition(crop, said, cfg)
    with timer("hooks"):
        hooks = make_hooks(cfg)
    with timer("generate"):
        job, drawn = generate(scene, said, plan, crop, condition, cfg, hooks, points,
                              target_mask)
    with timer("score"):
        drawn = finish([to_output(m, cfg, scene, said) for m in drawn], hooks, job)
        candidates = score(drawn, scene, said, points, target_mask, cfg)
    with timer("hooks"):
        chosen = select(candidates, hooks, job)
    return Result(cfg, scene, said, plan, crop, [c.motion for c in chosen],
                  [c.scores for c in chosen], candidates, {h.name: h.report() for h in hooks},
                  timer.seconds, condition)


def to_output(motion: Motion, cfg: PipelineConfig, scene: Scene, said: Grounding) -> Motion:
    """A drawn motion as the user gets it: at `cfg.fps` (explicit resampling), the instruction
    as its text, the scene and the grounding in its meta."""
    if abs(motion.fps - cfg.fps) > 1e-9:
        motion = motion.resample(cfg.fps)
    return motion.copy(text=cfg.text, meta=dict(motion.meta, scene=scene.name,
                                                grounding=said.to_dict()))


def generate_in_scene(scene: str | Scene, text: str, **settings: Any) -> Result:
    """`run` from Python: `generate_in_scene("demo:office", "sit on the armchair", num=2)`."""
    if isinstance(scene, str):
        return run(PipelineConfig(scene=scene, text=text, **settings))
    return run(PipelineConfig(scene=getattr(scene, "name", "") or "scene", text=text,
                              **settings), scene=scene)


def config_dict(cfg: PipelineConfig) -> dict[str, Any]:
    return asdict(cfg)
