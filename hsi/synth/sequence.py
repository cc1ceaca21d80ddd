"""Compound motions: walk to a chair and sit down, stand up and walk to the bed and lie down, ...

`MotionSequence` is a small state machine (standing / seated / lying) that appends phases as
`PoseTracks` and assembles the whole clip once, so every bone length is exact across the joins.
Phases: `walk_to` (`hsi.synth.walk.walk_tracks` along a `scenes.navigation.plan_path` path when
a scene is given, a straight line otherwise), `sit_down` / `stand_up` (`hsi.synth.sit`),
`lie_down` / `get_up` (`hsi.synth.lie`) and `hold`. Between a standing end and the next phase's
stance a step-turn (`posing.step_turn`) moves the feet, so planted feet never slide at a join.

Joins. Every phase starts and ends at rest (quintic transitions, walks with start and end
pauses), so velocities match at the joins (zero on both sides). The remaining pose difference
at a join (trunk, arms, pelvis height of one phase's end vs the next one's start) is removed by
an offset that decays with a quintic over `BLEND_S` seconds: the first frame equals the previous
frame exactly, with zero velocity and acceleration added at both ends of the blend. Feet are
never blended: a phase that starts standing starts from the feet where the last one left them.
"""

from __future__ import annotations

import math
from dataclasses import fields

import numpy as np

from hsi.synth.floor import FloorPlan, get_up_floor_tracks, lie_floor_tracks
from hsi.synth.free_pose import free_pose_tracks
from hsi.synth.gestures import gesture_tracks
from hsi.synth.in_place import crouch_tracks, jump_tracks
from hsi.synth.keys import ramp
from hsi.synth.lie import LiePlan, get_up_tracks, lie_down_tracks, plan_lie
from hsi.synth.parametric_body import BodyShape, PoseTracks, assemble, forward_of
from hsi.synth.posing import fit_pelvis_height, stand_pelvis_height, step_turn, to_support
from hsi.synth.running import RunStyle, run_tracks
from hsi.synth.sit import SitPlan, plan_sit, sit_down_tracks, stand_up_tracks
from hsi.synth.stepping import reversed_tracks, sidestep_tracks, turn_tracks
from hsi.synth.supports import Support, meta_supports
from hsi.synth.walk import WalkStyle, walk_tracks
from msq.motion import Motion

BLEND_S = 0.4
_FEET = ("ankles", "foot_pitch", "foot_yaw")
_ANGLES = ("pelvis_yaw",)


def _frame(tr: PoseTracks, k: int) -> PoseTracks:
    return tr.slice(k, k + 1) if k >= 0 else tr.slice(tr.num_frames + k, tr.num_frames + k + 1)


def _with_ik_arms(shape: BodyShape, tr: PoseTracks) -> PoseTracks:
    """Tracks whose arms follow angles, re-expressed as wrist targets (so they concatenate with
    the sit/lie phases, which place the hands by IK), and with explicit knee poles."""
    if tr.wrist_targets is None:
        tr = tr.copy(wrist_targets=assemble(shape, tr).astype(np.float64)[:, [20, 21]])
    if tr.knee_pole is None:
        tr = tr.copy(knee_pole=np.repeat(forward_of(tr.pelvis_yaw)[:, None], 2, axis=1))
    return tr


def blend_join(prev_last: PoseTracks, nxt: PoseTracks, fps: float, seconds: float = BLEND_S
               ) -> PoseTracks:
    """`nxt` with the difference to `prev_last` (one frame) at its start decaying to zero over
    `seconds` (module docstring); feet tracks are left alone (they must already agree)."""
    n = nxt.num_frames
    w = 1.0 - ramp(np.arange(n) / fps, 0.0, seconds)
    changes = {}
    for f in fields(PoseTracks):
        if f.name in _FEET:
            continue
        a, b = getattr(prev_last, f.name), getattr(nxt, f.name)
        if a is None or b is None:
            continue
        d = a[0] - b[0]
        if f.name in _ANGLES:
            d = (d + math.pi) % (2 * math.pi) - math.pi
        changes[f.name] = b + d * w.reshape(-1, *([1] * (b.ndim - 1)))
    return nxt.copy(**changes)


class MotionSequence:
    """Builds one compound motion phase by phase (module docstring). Start: standing at
    `start_xy` facing `start_yaw`, feet `stance` apart (default the hip width)."""

    def __init__(self, shape: BodyShape, rng: np.random.Generator, *, start_xy=(0.0, 0.0),
                 start_yaw: float = 0.0, scene=None, fps: float = 30.0,
                 walk_style: WalkStyle | None = None) -> None:
        self.shape, self.rng, self.fps, self.scene = shape, rng, float(fps), scene
        self.style = walk_style or WalkStyle.sample(rng, shape)
        self._grid = None
        first = _with_ik_arms(shape, PoseTracks.standing(shape, 1, tuple(start_xy), start_yaw))
        first.pelvis[:, 2] = stand_pelvis_height(shape, first)
        self.parts: list[PoseTracks] = [first]
        self.segments: list[dict] = []
        self.state: str = "standing"
        self.plan: SitPlan | LiePlan | FloorPlan | None = None

    # -- bookkeeping -------------------------------------------------------------------------
    @property
    def num_frames(self) -> int:
        return sum(p.num_frames for p in self.parts)

    @property
    def last(self) -> PoseTracks:
        return _frame(self.parts[-1], -1)

    def _append(self, tr: PoseTracks, action: str, blend: bool = True, **info) -> None:
        """Append `tr`, whose first frame continues the last frame (it is dropped)."""
        tr = _with_ik_arms(self.shape, tr)
        if blend:
            tr = blend_join(self.last, tr, self.fps)
            tr = fit_pelvis_height(self.shape, tr, self.fps)
        start = self.num_frames - 1
        self.parts.append(tr.slice(1, tr.num_frames))
        self.segments.append({"action": action, "start": start, "stop": self.num_frames, **info})

    def _require(self, state: str, what: str) -> None:
        if self.state != state:
            raise ValueError(f"{what} needs the body {state}, it is {self.state}")

    def _step_to(self, ankles: np.ndarray, yaw: float, foot_yaw: np.ndarray | None = None
                 ) -> None:
        """Step-turn from the current stance to `ankles` `(2, 3)` facing `yaw` (if needed)."""
        last = self.last
        a0, yaw0 = last.ankles[0], float(last.pelvis_yaw[0])
        turn = (yaw - yaw0 + math.pi) % (2 * math.pi) - math.pi
        if abs(abs(turn) - math.pi) < math.radians(15) and self.rng.uniform(-1, 1) * turn < 0:
            turn -= math.copysign(2 * math.pi, turn)  # an about-turn may go either way
        moved = float(np.linalg.norm(a0 - ankles, axis=1).max())
        if moved < 0.02 and abs(turn) < math.radians(8):
            return
        tr = step_turn(self.shape, self.rng, self.fps, ankles0=a0, yaw0=yaw0, ankles1=ankles,
                       yaw1=yaw0 + turn, pelvis_z=float(last.pelvis[0, 2]),
                       foot_yaw0=last.foot_yaw[0], foot_yaw1=foot_yaw)
        self._append(tr, "turn")

    def grid(self):
        if self._grid is None and self.scene is not None:
            from scenes.navigation import OccupancyGrid

            self._grid = OccupancyGrid.from_scene(self.scene)
        return self._grid

    # -- phases ------------------------------------------------------------------------------
    def hold(self, seconds: float, action: str | None = None) -> MotionSequence:
        """Stay still for `seconds` (seated, lying or standing)."""
        n = max(1, int(round(seconds * self.fps)))
        self._append(PoseTracks.concatenate([self.last] * (n + 1)),
                     action or {"seated": "sit", "lying": "lie"}.get(self.state, "stand"),
                     blend=False)
        return self

    def walk_to(self, goal_xy, speed: float | None = None) -> MotionSequence:
        """Walk from here to `goal_xy` (A* in the scene when there is one; a start or goal on
        blocked floor moves to the nearest free cell)."""
        self._require("standing", "walk_to")
        here = self.last.ankles[0].mean(0)[:2]
        goal = np.asarray(goal_xy, float)[:2]
        grid = self.grid()
        if grid is not None:
            from scenes.navigation import plan_path

            start = here if grid.is_free(here[None])[0] else _nearest_free(grid, here)
            goal = goal if grid.is_free(goal[None])[0] else _nearest_free(grid, goal)
            path = plan_path(grid, start, goal)
        else:
            path = np.stack([here, goal])
        style = self.style if speed is None else WalkStyle(**{**vars(self.style),
                                                              "speed": float(speed)})
        tr, _ = walk_tracks(path, self.shape, style, self.fps)
        self._step_to(tr.ankles[0], float(tr.pelvis_yaw[0]), tr.foot_yaw[0])
        self._append(tr, "walk")
        return self

    def walk_path(self, path_xy, speed: float | None = None, backward: bool = False,
                  action: str = "walk") -> MotionSequence:
        """Walk along `path_xy` `(N, 2)` from its first point (a circle, an arc: no planning);
        `backward` walks it facing away from where it goes (`stepping.reversed_tracks`)."""
        self._require("standing", "walk_path")
        path = np.asarray(path_xy, float)[:, :2]
        style = self.style if speed is None else WalkStyle(**{**vars(self.style),
                                                              "speed": float(speed)})
        if backward:
            tr = reversed_tracks(walk_tracks(path[::-1], self.shape, style, self.fps)[0])
        else:
            tr, _ = walk_tracks(path, self.shape, style, self.fps)
        self._step_to(tr.ankles[0], float(tr.pelvis_yaw[0]), tr.foot_yaw[0])
        self._append(tr, action, backward=bool(backward))
        return self

    def sidestep(self, to_left: bool, steps: int, step: float = 0.2) -> MotionSequence:
        """`steps` side steps of `step` m to the left or right, facing the same way."""
        self._require("standing", "sidestep")
        tr = sidestep_tracks(self.shape, self.last, self.rng, self.fps, to_left=to_left,
                             steps=steps, step=step)
        self._append(tr, "sidestep", side="left" if to_left else "right", steps=int(steps))
        return self

    def turn(self, degrees: float) -> MotionSequence:
        """Turn on the spot by `degrees` (+ = left, 20-200) with a step-turn."""
        self._require("standing", "turn")
        self._append(turn_tracks(self.shape, self.last, self.rng, self.fps, degrees),
                     "turn in place", degrees=round(float(degrees), 2))
        return self

    def gesture(self, kind: str, hand: str | None = None) -> MotionSequence:
        """An arm gesture standing (`hsi.synth.gestures`: wave, raise, point, clap, punch)."""
        self._require("standing", "gesture")
        tr, record = gesture_tracks(kind, self.shape, self.last, self.rng, self.fps, hand)
        self._append(tr, record.pop("kind"), **record)
        return self

    def free_pose(self, keys: int | None = None) -> MotionSequence:
        """Arms, trunk and knees through random poses, feet planted (`hsi.synth.free_pose`)."""
        self._require("standing", "free_pose")
        tr, record = free_pose_tracks(self.shape, self.last, self.rng, self.fps, keys)
        self._append(tr, record.pop("kind"), **record)
        return self

    def crouch(self, kind: str | None = None) -> MotionSequence:
        """Crouch and stand back up (`hsi.synth.in_place`: "squat" or "pick up")."""
        self._require("standing", "crouch")
        tr, record = crouch_tracks(self.shape, self.last, self.rng, self.fps, kind)
        self._append(tr, record.pop("kind"), **record)
        return self

    def jump(self, forward: bool | None = None, jumps: int | None = None) -> MotionSequence:
        """Jump on the spot or forward, once or several times (`hsi.synth.in_place`)."""
        self._require("standing", "jump")
        tr, record = jump_tracks(self.shape, self.last, self.rng, self.fps, forward=forward,
                                 jumps=jumps)
        self._append(tr, "jump", **record)
        return self

    def run(self, distance: float | None = None, speed: float | None = None) -> MotionSequence:
        """Run straight ahead about `distance` m and stop (`hsi.synth.running`)."""
        self._require("standing", "run")
        style = RunStyle.sample(self.rng, self.shape, speed)
        tr, record = run_tracks(self.shape, self.last, self.rng, self.fps, distance, style)
        self._append(tr, "run", **record)
        return self

    def walk_to_support(self, support, action: str = "sit", speed: float | None = None,
                        instance_id: int | None = None) -> MotionSequence:
        """Walk to a free spot in front of where the body will sit on (`action` "sit") or sit
        on the edge of (`action` "lie") `support`; `sit_down` / `lie_down` then turn and step
        the rest of the way. To a seat of the scene's `instance_id` the spot is
        `scenes.approach.approach_pose(..., "sit")`; a bed's approach pose faces its foot
        end, while lying starts from a long side, so lying walks to `approach_xy` instead."""
        here = self.last.ankles[0].mean(0)[:2]
        if action == "sit" and instance_id is not None and self.scene is not None:
            from scenes.approach import approach_pose

            xy, _ = approach_pose(self.scene, instance_id, "sit", self.grid(), start_xy=here)
            return self.walk_to(xy, speed)
        probe_rng = np.random.default_rng(0)  # only to find the spot; the real plan comes later
        if action == "lie":
            sit = plan_lie(support, self.shape, probe_rng, start_xy=here).sit
        else:
            sit = plan_sit(support, self.shape, probe_rng, spot_xy=here)
        return self.walk_to(approach_xy(self, sit.ankles.mean(0)[:2], sit.support.facing),
                            speed)

    def sit_down(self, support, *, hold_s: float = 0.0, **plan_kw) -> MotionSequence:
        """Turn (step) to stand with the back to `support` and sit down on it."""
        self._require("standing", "sit_down")
        here = self.last.ankles[0].mean(0)[:2]
        plan = plan_sit(support, self.shape, self.rng, spot_xy=here, **plan_kw)
        self._step_to(plan.ankles, plan.yaw)
        tr, _ = sit_down_tracks(plan, self.shape, self.fps, hold_s)
        self._append(tr, "sit", target=plan.support.label)
        self.state, self.plan = "seated", plan
        return self

    def stand_up(self) -> MotionSequence:
        self._require("seated", "stand_up")
        tr, _ = stand_up_tracks(self.plan, self.shape, self.fps, hold_s=0.0, after_s=0.2)
        self._append(tr, "stand up", target=self.plan.support.label)
        self.state, self.plan = "standing", None
        return self

    def lie_down(self, support, *, hold_s: float = 0.0, **plan_kw) -> MotionSequence:
        """Step to the near long edge of `support`, sit on it and lie down; `support` None:
        lie down on the floor where the body stands (`hsi.synth.floor`)."""
        self._require("standing", "lie_down")
        if support is None:
            tr, plan = lie_floor_tracks(self.shape, self.last, self.rng, self.fps, hold_s)
            self._append(tr, "lie", surface="floor")
            self.state, self.plan = "lying", plan
            return self
        here = self.last.ankles[0].mean(0)[:2]
        plan = plan_lie(support, self.shape, self.rng, start_xy=here, **plan_kw)
        self._step_to(plan.sit.ankles, plan.sit.yaw)
        tr, _ = lie_down_tracks(plan, self.shape, self.fps, hold_s)
        self._append(tr, "lie", target=plan.support.label)
        self.state, self.plan = "lying", plan
        return self

    def get_up(self) -> MotionSequence:
        self._require("lying", "get_up")
        if isinstance(self.plan, FloorPlan):
            self._append(get_up_floor_tracks(self.shape, self.plan, self.rng, self.fps),
                         "get up", surface="floor")
        else:
            tr, _ = get_up_tracks(self.plan, self.shape, self.fps, hold_s=0.0, after_s=0.2)
            self._append(tr, "get up", target=self.plan.support.label)
        self.state, self.plan = "standing", None
        return self

    # -- output ------------------------------------------------------------------------------
    def tracks(self) -> PoseTracks:
        return PoseTracks.concatenate(self.parts)

    def motion(self, text: str = "") -> Motion:
        """The whole sequence as a Motion; meta "segments" lists each phase's frames."""
        joints = assemble(self.shape, self.tracks())
        meta = {"generator": "hsi.synth.sequence", "segments": self.segments,
                "foot_heights": [float(self.shape.ankle_height), float(self.shape.toe_height)],
                "stature": round(float(self.shape.stature), 4)}
        return Motion(joints=joints, fps=self.fps, text=text, meta=meta)


# -- scene helpers --------------------------------------------------------------------------------
def _nearest_free(grid, xy: np.ndarray, search: float = 1.0) -> np.ndarray:
    cells = np.argwhere(grid.free)
    pts = grid.centre_of(cells)
    d = np.linalg.norm(pts - xy, axis=1)
    k = int(np.argmin(d))
    if d[k] > search:
        raise ValueError(f"no free floor within {search} m of {tuple(np.round(xy, 2))}")
    return pts[k]


def scene_support(scene, instance_id: int, action: str) -> Support:
    """The `action` ("sit"/"lie") support of an instance, from the scene's layout records."""
    found = [s for s in meta_supports(scene) or [] if s.instance_id == instance_id
             and s.action == action]
    if not found:
        raise ValueError(f"instance {instance_id} has no {action!r} support in scene.meta")
    return found[0]


def armrest_height(scene, instance_id: int) -> float | None:
    """Armrest height (m) of an armchair or sofa of a layout scene (its kind's default arm
    height times the z scale), None for other furniture."""
    from scenes.furniture import KINDS

    rec = ((scene.meta or {}).get("objects") or {}).get(str(instance_id)) or {}
    kind = rec.get("kind")
    if kind not in ("armchair", "sofa"):
        return None
    return float(KINDS[kind].params["arm_height"].default) * float((rec.get("scale") or
                                                                     [1, 1, 1])[2])


def approach_xy(seq: MotionSequence, stance: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """A spot to walk to, 0.25-0.6 m out from a seat stance `(2,)` along `normal` `(2,)` (the
    first free one in the scene's grid; without a scene 0.3 m)."""
    grid = seq.grid()
    if grid is None:
        return stance + 0.3 * normal
    for d in (0.25, 0.35, 0.45, 0.6):
        xy = stance + d * normal
        if grid.is_free(xy[None])[0]:
            return xy
    return _nearest_free(grid, stance + 0.3 * normal)


def walk_and_sit(scene, instance_id: int, shape: BodyShape, rng: np.random.Generator,
                 start_xy, start_yaw: float = 0.0, hold_s: float = 1.0, **plan_kw) -> Motion:
    """Walk from `start_xy` to the seat `instance_id` of `scene` and sit down on it."""
    seq = MotionSequence(shape, rng, start_xy=start_xy, start_yaw=start_yaw, scene=scene)
    sup = scene_support(scene, instance_id, "sit")
    plan_kw.setdefault("armrest_height", armrest_height(scene, instance_id))
    seq.walk_to_support(sup, "sit", instance_id=instance_id).sit_down(sup, **plan_kw)
    seq.hold(hold_s)
    return seq.motion(f"a person walks to the {sup.label or 'seat'} and sits down")


def stand_up_and_walk(scene, instance_id: int, goal_xy, shape: BodyShape,
                      rng: np.random.Generator, hold_s: float = 0.5) -> Motion:
    """Seated on `instance_id`, stand up and walk to `goal_xy`."""
    sup = scene_support(scene, instance_id, "sit")
    plan = plan_sit(sup, shape, rng, armrest_height=armrest_height(scene, instance_id))
    seq = MotionSequence(shape, rng, start_xy=plan.ankles.mean(0)[:2], start_yaw=plan.yaw,
                         scene=scene)
    seq.parts = [_with_ik_arms(shape, _frame(sit_down_tracks(plan, shape, seq.fps, 0.0)[0],
                                             -1))]
    seq.state, seq.plan = "seated", plan
    seq.hold(hold_s).stand_up().walk_to(goal_xy)
    return seq.motion(f"a person stands up from the {sup.label or 'seat'} and walks away")


def stand_up_walk_and_lie(scene, seat_id: int, bed_id: int, shape: BodyShape,
                          rng: np.random.Generator, hold_s: float = 1.0) -> Motion:
    """Seated on `seat_id`, stand up, walk to the bed (or sofa) `bed_id` and lie down on it."""
    sup = scene_support(scene, seat_id, "sit")
    bed = scene_support(scene, bed_id, "lie")
    plan = plan_sit(sup, shape, rng, armrest_height=armrest_height(scene, seat_id))
    seq = MotionSequence(shape, rng, start_xy=plan.ankles.mean(0)[:2], start_yaw=plan.yaw,
                         scene=scene)
    seq.parts = [_with_ik_arms(shape, _frame(sit_down_tracks(plan, shape, seq.fps, 0.0)[0],
                                             -1))]
    seq.state, seq.plan = "seated", plan
    seq.hold(0.5).stand_up().walk_to_support(bed, "lie").lie_down(bed).hold(hold_s)
    return seq.motion(f"a person stands up and walks to the {bed.label or 'bed'} and lies down")


__all__ = ["BLEND_S", "MotionSequence", "approach_xy", "armrest_height", "blend_join",
           "scene_support", "stand_up_and_walk", "stand_up_walk_and_lie", "to_support",
           "walk_and_sit"]
