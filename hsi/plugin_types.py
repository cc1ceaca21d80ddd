"""What flows along the pipeline, and the call signature of every plugin kind, in one place.

The spine (`hsi.pipeline`) passes these values from arrow to arrow:

    Grounding  the sentence understood: action, target instance, why, the model's sentence
    Plan       the planner's answer: pelvis path and facing at the generator's frame rate
    SceneCrop  afford-motion's crop of the scene around the plan (points + 4x4 transform)
    GenerationJob  everything a generator needs for one request
    Candidate  one generated motion in the scene frame with its scores

Plugin kinds (`hsi.registry.KINDS`), each a callable registered by name (built-ins) or through
the entry-point group `msq_hsi.plugins` (third-party packages); hydra configs pick them by name:

    scene_loader  (source: str, **options) -> scenes.scene.Scene
    scorer        (motion, scene_points, target_mask, action, *, scene, fps, **options)
                  -> dict[str, float]
    sampler_hook  (**options) -> SamplerHook   (a factory: one hook object per request)
    planner       (scene, grounding, *, start_xy, fps, seed, **options) -> Plan
    exporter      (motion, path, *, scene, scores, transform, scene_id, **options) -> Path
    generator     (job: GenerationJob) -> list[Motion]

The protocols below spell each out; a plugin need not inherit from anything.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    from msq.motion import Motion
    from msq.tasks.common import FrameHook
    from scenes.points import ScenePoints
    from scenes.scene import Scene

ACTIONS = ("walk", "sit", "stand up", "lie", "free")


# -- values along the spine -------------------------------------------------------------------
@dataclass(frozen=True)
class Grounding:
    """The instruction understood in the scene. `action` is one of `ACTIONS` ("free": a
    sentence with no scene action, generated from text alone at the start pose); `target_id`
    the instance acted on (None for "free"); `reference` the words that named it; `why` how it
    was chosen, in words; `motion_text` the sentence the motion model is given (in the
    vocabulary its captions use)."""

    text: str
    action: str
    target_id: int | None
    target_label: str | None
    reference: str | None
    why: str
    motion_text: str

    def to_dict(self) -> dict[str, Any]:
        return {"text": self.text, "action": self.action, "target_id": self.target_id,
                "target_label": self.target_label, "reference": self.reference,
                "why": self.why, "motion_text": self.motion_text}


@dataclass
class Plan:
    """A planner's answer, in the scene frame at `fps`: `pelvis` `(T, 3)` metres, `yaw` `(T,)`
    radians (0 faces +y, counter-clockwise), the floor `path` `(N, 2)` it walks, the start and
    approach poses, the `anchor` frame that must touch the target (goal distance), `phases`
    `[(name, first, last)]` and free-form `info` for the summary."""

    fps: float
    pelvis: np.ndarray
    yaw: np.ndarray
    path: np.ndarray
    start_xy: np.ndarray
    start_yaw: float
    goal_xy: np.ndarray
    goal_yaw: float
    anchor: int
    phases: list[tuple[str, int, int]] = field(default_factory=list)
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def frames(self) -> int:
        return len(self.pelvis)

    def to_dict(self) -> dict[str, Any]:
        return {"fps": self.fps, "frames": self.frames, "duration_s": self.frames / self.fps,
                "start_xy": np.round(self.start_xy, 3).tolist(),
                "start_yaw_deg": round(float(np.degrees(self.start_yaw)), 1),
                "goal_xy": np.round(self.goal_xy, 3).tolist(),
                "goal_yaw_deg": round(float(np.degrees(self.goal_yaw)), 1),
                "path_m": round(float(np.linalg.norm(np.diff(self.path, axis=0), axis=1).sum()),
                                3) if len(self.path) > 1 else 0.0,
                "anchor": self.anchor, "phases": [list(p) for p in self.phases], **self.info}


@dataclass
class SceneCrop:
    """afford-motion's crop: `points` in the crop frame, `matrix` `(4, 4)` scene -> crop."""

    points: ScenePoints
    matrix: np.ndarray
    size: float


@dataclass
class SceneMap:
    """The scene condition of a request: stage 1's affordance map `map` `(N, 6)` (in
    `affordance.maps.JOINTS` order, values in [0, 1]) on the crop's `points` (crop frame),
    `matrix` scene -> crop, and where it came from (`source`: "model" or "oracle")."""

    points: ScenePoints
    map: np.ndarray
    matrix: np.ndarray
    source: str


@dataclass
class GenerationJob:
    """One request, as a generator sees it. `points` / `target_mask`: the scene sample used for
    scoring (scene frame); `condition`: the scene condition (None until stage 1: see
    `hsi.pipeline`); `hooks`: this request's sampler hooks; `num`: the motions wanted (a
    rerank hook asks the generator for more: `samples`)."""

    scene: Scene
    grounding: Grounding
    plan: Plan | None
    crop: SceneCrop | None
    condition: Any
    points: ScenePoints
    target_mask: np.ndarray | None
    num: int
    samples: int
    seed: int
    options: dict[str, Any]
    frame_hook: FrameHook | None = None


@dataclass
class Candidate:
    """A generated motion in the scene frame, its index among the drawn ones, its scores."""

    motion: Motion
    index: int
    scores: dict[str, float] = field(default_factory=dict)


# -- one protocol per plugin kind ---------------------------------------------------------------
@runtime_checkable
class SceneLoaderPlugin(Protocol):
    """`loader(source, **options) -> Scene`. Optional attributes tell auto dispatch what it
    reads: `prefixes` (e.g. ("matterport:",)), `suffixes` (e.g. (".e57",)), `folders` (a callable
    `Path -> bool` for folders it takes). Without them the loader is reached by name only
    (`loader=NAME`)."""

    def __call__(self, source: str, **options: Any) -> Scene: ...


@runtime_checkable
class ScorerPlugin(Protocol):
    """`scorer(motion, scene_points, target_mask, action, *, scene, fps, **options)`: figures
    of a Motion (or joints `(T, 22, 3)`) against `ScenePoints` in the same frame;
    `target_mask` `(N,)` bool or None; `action` picks the anchor frame. Returns named floats
    (the built-ins: goal_distance, contact, non_collision, foot_skating, floor_penetration_*)."""

    def __call__(self, motion: Any, scene_points: Any, target_mask: np.ndarray | None = None,
                 action: str = "", *, scene: Any = None, fps: float | None = None,
                 **options: Any) -> dict[str, float]: ...


class SamplerHook(Protocol):
    """One request's hook (made by a `sampler_hook` factory `(**options) -> SamplerHook`).

    - `samples(num)`: how many candidates to draw for `num` wanted (rerank: num x n);
    - `frame_hook(job)`: None, or a `msq.tasks.common.FrameHook` the generator hands to the
      sampler's redraw seat (resample: flag frames that collide);
    - `select(candidates, job)`: the indices of the `job.num` candidates to keep (identity for
      hooks that do not choose);
    - `report()`: what the hook decided, for the summary (JSON-friendly);
    - optionally `finish(motions, job)`: the drawn motions (scene frame) changed before they
      are scored, one out per one in (footclean: the foot contact cleanup)."""

    name: str

    def samples(self, num: int) -> int: ...

    def frame_hook(self, job: GenerationJob) -> FrameHook | None: ...

    def select(self, candidates: Sequence[Candidate], job: GenerationJob) -> list[int]: ...

    def report(self) -> dict[str, Any]: ...


@runtime_checkable
class PlannerPlugin(Protocol):
    """`planner(scene, grounding, *, start_xy, fps, seed, **options) -> Plan`: where the body
    goes for the grounded action (start pose, approach pose, pelvis path and facing at `fps`).
    `start_xy` None lets the planner choose a start. Raises `scenes.navigation.NoPathError`
    (`.blocked` = "start" or "goal") when the target cannot be reached."""

    def __call__(self, scene: Scene, grounding: Grounding, *, start_xy: np.ndarray | None,
                 fps: float, seed: int, **options: Any) -> Plan: ...


@runtime_checkable
class ExporterPlugin(Protocol):
    """`exporter(motion, path, *, scene, scores, transform, scene_id, **options) -> Path`:
    writes one file atomically. An optional `suffix` attribute (".fbx") names its extension."""

    def __call__(self, motion: Motion, path: str | os.PathLike, **options: Any) -> Path: ...


@runtime_checkable
class GeneratorPlugin(Protocol):
    """`generator(job) -> list[Motion]`: `job.samples` motions in the scene frame for the
    grounded request (each Motion's meta says how it was made)."""

    def __call__(self, job: GenerationJob) -> list[Motion]: ...


PROTOCOLS: dict[str, type] = {
    "scene_loader": SceneLoaderPlugin, "scorer": ScorerPlugin, "sampler_hook": SamplerHook,
    "planner": PlannerPlugin, "exporter": ExporterPlugin, "generator": GeneratorPlugin,
}
