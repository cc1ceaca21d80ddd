"""The built-in `planner` plugin "astar": where the body goes for a grounded instruction.

    start pose -> A* on the floor occupancy grid -> the approach pose -> the action's own moves

Start: `start_xy` (must be free floor: a start inside furniture is a `NoPathError` with
`blocked="start"`), else a seeded choice among the free floor points that the target's approach
pose can be reached from, `start_distance` m away in a straight line (the nearest reachable ones
when none is that far). The body starts facing along its path.

Per action (approach poses from `scenes.approach.approach_pose`; seats and beds from
`hsi.synth.supports.scene_supports`):
- walk: walk to the "stand" approach pose, turn to face the object, hold;
- sit: walk to the "sit" approach pose in front of the seat, turn the back to it, move back and
  down onto the seat (pelvis `seat_pelvis` m above the seat surface), hold;
- lie: sit on the bed's (or sofa's) edge as above, then turn a quarter turn towards the foot end
  while the pelvis moves onto the lying surface (`lie_pelvis` m above it), hold;
- stand up: start seated on the object, rise and step out to the front of the seat, walk
  `walk_away` m on (or to `start_xy` when given: for a stand-up it is where to go), hold;
- free: no path; the start pose only (the generator places a text-only motion there).

Walks follow the A* path at `speed` m/s with `ease` s of acceleration and deceleration; the
facing follows the direction of travel. When the whole plan is longer than the generator's
window (`max_seconds`), the walking speed is raised up to `max_speed`; beyond that the plan is
refused (`PlanError`, naming the path length and what fits). All positions are in the scene
frame, at `fps` (the generator's rate), pelvis heights above the floor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING, Any

import numpy as np

from hsi.plugin_types import Grounding, Plan
from hsi.registry import register

if TYPE_CHECKING:
    from scenes.navigation import OccupancyGrid
    from scenes.scene import Scene


class PlanError(ValueError):
    """A plan that cannot be made (too long for the generator's window, bad options)."""


@dataclass
class AstarConfig:
    """Options of the astar planner (`planner_options` in configs/generate.yaml)."""

    speed: float = 1.1             # m/s walking
    max_speed: float = 1.6         # m/s, when the plan must be compressed into the window
    ease: float = 0.5              # s of acceleration at the start and braking at the end
    pelvis_height: float = 0.92    # m, standing (the tokenizer's canonical adult)
    seat_pelvis: float = 0.13      # m, pelvis joint above a seat surface when seated
    lie_pelvis: float = 0.10       # m, pelvis joint above the surface when lying
    turn_s: float = 0.6            # s, a turn on the spot
    sit_s: float = 1.4             # s, sitting down (or rising)
    lie_s: float = 1.8             # s, from sitting on the edge to lying
    hold_s: float = 1.0            # s, holding the final pose
    walk_away: float = 1.2         # m, walked after standing up
    start_distance: list[float] = field(default_factory=lambda: [2.0, 3.5])  # m
    max_seconds: float | None = None   # the generator's window (set by the pipeline)

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, float) and not (math.isfinite(v) and v >= 0):
                raise PlanError(f"planner option {f.name}={v}: expected a number >= 0")
        if not 0 < self.speed <= self.max_speed <= 4.0:
            raise PlanError(f"speed={self.speed}, max_speed={self.max_speed}: expected "
                            "0 < speed <= max_speed <= 4 m/s")
        if len(self.start_distance) != 2 or not 0 < self.start_distance[0] <= \
                self.start_distance[1]:
            raise PlanError(f"start_distance={self.start_distance}: expected [low, high] m")


_GRIDS: dict[int, tuple[Any, Any]] = {}


def grid_of(scene: Scene) -> OccupancyGrid:
    """The scene's occupancy grid, built once per scene object (kept while the scene lives)."""
    from scenes.navigation import OccupancyGrid

    key = id(scene)
    hit = _GRIDS.get(key)
    if hit is None or hit[0] is not scene:
        if len(_GRIDS) > 16:
            _GRIDS.clear()
        hit = _GRIDS[key] = (scene, OccupancyGrid.from_scene(scene))
    return hit[1]


# -- small kinematic pieces (each returns (xy (n, 2), z (n,), yaw (n,))) -------------------------
def _smooth(n: int) -> np.ndarray:
    """Quintic ease 0 -> 1 over n samples (zero velocity and acceleration at both ends)."""
    u = np.linspace(0.0, 1.0, n) if n > 1 else np.ones(1)
    return u ** 3 * (10 - 15 * u + 6 * u ** 2)


def _angle_to(a: float, b: float) -> float:
    """b expressed as the angle nearest to a (same direction)."""
    return a + (b - a + math.pi) % (2 * math.pi) - math.pi


def _yaw_of(d: np.ndarray) -> float:
    return float(math.atan2(-d[0], d[1]))


def _walk(path: np.ndarray, speed: float, ease: float, fps: float, z: float, yaw0: float
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions along `path` `(N, 2)` with a trapezoid speed profile; facing along travel."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    length = float(arc[-1])
    if length < 1e-6:
        return path[:1].copy(), np.full(1, z), np.full(1, yaw0)
    ease = min(ease, length / speed)  # a short walk never reaches full speed
    total = length / speed + ease
    t = np.arange(0.0, total + 1e-9, 1.0 / fps)
    t = np.append(t, total) if total - t[-1] > 0.5 / fps else t
    # distance of a trapezoid profile with ramps of `ease` s: v = speed in the middle
    s = np.where(t < ease, 0.5 * speed * t ** 2 / max(ease, 1e-9),
                 np.where(t > total - ease, length - 0.5 * speed * (total - t) ** 2 /
                          max(ease, 1e-9), speed * (t - ease / 2)))
    s = np.clip(s, 0.0, length)
    xy = np.stack([np.interp(s, arc, path[:, 0]), np.interp(s, arc, path[:, 1])], axis=1)
    yaw = np.empty(len(xy))
    cur = yaw0
    look = max(1, int(round(0.25 * fps)))  # facing from 0.25 s ahead: corners are turned smoothly
    for i in range(len(xy)):
        d = xy[min(i + look, len(xy) - 1)] - xy[i]
        if np.linalg.norm(d) > 0.02:
            cur = _angle_to(cur, _yaw_of(d))
        yaw[i] = cur
    return xy, np.full(len(xy), z), yaw


def _move(xy0: np.ndarray, xy1: np.ndarray, z0: float, z1: float, yaw0: float, yaw1: float,
          seconds: float, fps: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A smooth move from one pose to another (position, height and facing together)."""
    n = max(2, int(round(seconds * fps)))
    w = _smooth(n)[1:]
    xy = xy0 + (np.asarray(xy1) - xy0) * w[:, None]
    return xy, z0 + (z1 - z0) * w, yaw0 + (_angle_to(yaw0, yaw1) - yaw0) * w


def _hold(xy: np.ndarray, z: float, yaw: float, seconds: float, fps: float):
    n = max(1, int(round(seconds * fps)))
    return np.tile(xy, (n, 1)), np.full(n, z), np.full(n, yaw)


class _Track:
    """Phases appended one after another into one pelvis track."""

    def __init__(self) -> None:
        self.xy: list[np.ndarray] = []
        self.z: list[np.ndarray] = []
        self.yaw: list[np.ndarray] = []
        self.phases: list[tuple[str, int, int]] = []
        self.n = 0

    def add(self, name: str, piece: tuple[np.ndarray, np.ndarray, np.ndarray]) -> None:
        xy, z, yaw = piece
        if not len(xy):
            return
        self.xy.append(xy)
        self.z.append(z)
        self.yaw.append(yaw)
        self.phases.append((name, self.n, self.n + len(xy) - 1))
        self.n += len(xy)

    @property
    def last(self) -> tuple[np.ndarray, float, float]:
        return self.xy[-1][-1], float(self.z[-1][-1]), float(self.yaw[-1][-1])

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        pelvis = np.concatenate([np.concatenate(self.xy), np.concatenate(self.z)[:, None]], 1)
        return pelvis, np.unwrap(np.concatenate(self.yaw))


# -- the planner --------------------------------------------------------------------------------
def _default_start(grid: OccupancyGrid, goal: np.ndarray, cfg: AstarConfig, seed: int
                   ) -> np.ndarray:
    region = grid.region_of(goal)
    cells = np.argwhere(region)
    if not len(cells):
        from scenes.navigation import NoPathError

        raise NoPathError(f"the approach pose ({goal[0]:.2f}, {goal[1]:.2f}) has no free floor "
                          "around it", blocked="goal")
    xy = grid.centre_of(cells)
    d = np.linalg.norm(xy - goal, axis=1)
    lo, hi = cfg.start_distance
    pool = np.flatnonzero((d >= lo) & (d <= hi))
    if not len(pool):  # a small room: the farthest reachable points
        pool = np.argsort(d)[-max(1, len(d) // 20):]
    rng = np.random.default_rng(seed)
    return xy[int(rng.choice(pool))]


def _seat(scene: Scene, target: int, action: str, near: np.ndarray):
    from hsi.synth.supports import scene_supports

    found = [s for s in scene_supports(scene, action) if s.instance_id == target]
    if not found:
        raise PlanError(f"instance {target} has no {action!r} surface")
    return min(found, key=lambda s: float(np.linalg.norm(s.centre - near)))


def seat_point(seat, near: np.ndarray, depth: float = 0.2, side: float = 0.25) -> np.ndarray:
    """Where the pelvis sits on a seat rectangle when the body comes from `near` `(2,)`:
    `depth` m behind the front edge (the edge the seat faces out of) and laterally level with
    `near`, kept `side` m inside the side edges (the middle of a seat narrower than that)."""
    u, _ = seat.to_local(np.asarray(near, float))
    half_u, half_v = float(seat.half[0]), float(seat.half[1])
    u = float(np.clip(u, -max(half_u - side, 0.0), max(half_u - side, 0.0)))
    v = max(half_v - depth, -half_v)
    return seat.centre + u * seat.axes[0] + v * seat.axes[1]


def _sit_moves(track: _Track, seat, cfg: AstarConfig, fps: float) -> np.ndarray:
    xy, z, yaw = track.last
    facing = _yaw_of(seat.facing)
    spot = seat_point(seat, xy)
    track.add("turn", _move(xy, xy, z, z, yaw, facing, cfg.turn_s, fps))
    track.add("sit down", _move(xy, spot, z, seat.height + cfg.seat_pelvis, facing,
                                facing, cfg.sit_s, fps))
    return spot


def _walk_to(track: _Track, grid, start: np.ndarray, goal: np.ndarray, yaw0: float,
             cfg: AstarConfig, speed: float, fps: float) -> np.ndarray:
    from scenes.navigation import plan_path

    path = plan_path(grid, start, goal, spacing=0.05)
    track.add("walk", _walk(path, speed, cfg.ease, fps, cfg.pelvis_height, yaw0))
    return path


def _build(scene: Scene, g: Grounding, grid, start: np.ndarray | None, cfg: AstarConfig,
           speed: float, fps: float, seed: int) -> tuple[_Track, np.ndarray, dict]:
    from scenes.approach import approach_pose

    track, info = _Track(), {"speed_ms": speed}
    tid = g.target_id
    if g.action == "stand up":
        front, _ = approach_pose(scene, tid, "sit", grid)
        seat = _seat(scene, tid, "sit", front)
        facing = _yaw_of(seat.facing)
        spot = seat_point(seat, front)
        track.add("seated", _hold(spot, seat.height + cfg.seat_pelvis, facing, 0.5, fps))
        track.add("stand up", _move(spot, front, seat.height + cfg.seat_pelvis,
                                    cfg.pelvis_height, facing, facing, cfg.sit_s, fps))
        goal = (np.asarray(start, float) if start is not None else
                grid.nearest_free(front + seat.facing * cfg.walk_away, max_distance=1.5))
        path = _walk_to(track, grid, front, goal, facing, cfg, speed, fps)
        xy, z, yaw = track.last
        track.add("hold", _hold(xy, z, yaw, cfg.hold_s / 2, fps))
        info["seat"] = {"pelvis": np.round(spot, 3).tolist(), "height": seat.height}
        return track, path, info
    mode = "stand" if g.action == "walk" else "sit"
    goal, goal_yaw = approach_pose(scene, tid, mode, grid,
                                   start_xy=None if start is None else start)
    if start is None:
        start = _default_start(grid, goal, cfg, seed)
        info["start"] = "chosen (no start= given)"
    first = goal - start
    yaw0 = _yaw_of(first) if np.linalg.norm(first) > 1e-6 else goal_yaw
    path = _walk_to(track, grid, start, goal, yaw0, cfg, speed, fps)
    xy, z, yaw = track.last
    if g.action == "walk":
        track.add("turn", _move(xy, xy, z, z, yaw, goal_yaw, cfg.turn_s, fps))
    elif g.action == "sit":
        seat = _seat(scene, tid, "sit", goal)
        spot = _sit_moves(track, seat, cfg, fps)
        info["seat"] = {"pelvis": np.round(spot, 3).tolist(), "height": seat.height}
    elif g.action == "lie":
        seat = _seat(scene, tid, "sit", goal)
        bed = _seat(scene, tid, "lie", goal)
        _sit_moves(track, seat, cfg, fps)
        xy, z, yaw = track.last
        spot = bed.centre + bed.facing * min(0.1, float(bed.half[1]) / 2)
        track.add("lie down", _move(xy, spot, z, bed.height + cfg.lie_pelvis, yaw,
                                    _yaw_of(bed.facing), cfg.lie_s, fps))
        info["bed"] = {"centre": np.round(bed.centre, 3).tolist(), "height": bed.height}
    xy, z, yaw = track.last
    track.add("hold", _hold(xy, z, yaw, cfg.hold_s, fps))
    return track, path, info


@register("planner", "astar")
def astar(scene: Scene, grounding: Grounding, *, start_xy: Any = None, fps: float = 20.0,
          seed: int = 0, **options: Any) -> Plan:
    """The plan of the module docstring for `grounding` in `scene` at `fps`."""
    try:
        cfg = AstarConfig(**options)
    except TypeError as err:
        known = ", ".join(f.name for f in fields(AstarConfig))
        raise PlanError(f"astar planner: {err}; options: {known}") from None
    grid = grid_of(scene)
    start = None if start_xy is None else np.asarray(start_xy, dtype=np.float64).reshape(-1)[:2]
    if start is not None:
        from scenes.navigation import NoPathError

        if start.shape != (2,) or not np.isfinite(start).all():
            raise PlanError(f"start={start_xy}: expected [x, y] in metres")
        if not grid.is_free(start[None])[0]:
            raise NoPathError(f"the start ({start[0]:.2f}, {start[1]:.2f}) is not free floor "
                              f"(inside furniture, too close to it, or outside the room; "
                              f"clearance {grid.clearance_at(start)[0]:.2f} m)", blocked="start")
    if grounding.action == "free":
        xy = start if start is not None else grid.nearest_free(
            np.asarray(scene.bounds[:, :2].mean(0)))
        return Plan(fps, np.array([[*xy, cfg.pelvis_height]]), np.zeros(1), xy[None].copy(), xy,
                    0.0, xy, 0.0, 0, [("free", 0, 0)], {"start": "given" if start is not None
                                                        else "room centre"})
    speed = cfg.speed
    while True:
        track, path, info = _build(scene, grounding, grid, start, cfg, speed, fps, seed)
        seconds = track.n / fps
        if cfg.max_seconds is None or seconds <= cfg.max_seconds or speed >= cfg.max_speed:
            break
        speed = min(cfg.max_speed, speed * 1.1)
    if cfg.max_seconds is not None and seconds > cfg.max_seconds:
        length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
        raise PlanError(f"the plan takes {seconds:.1f} s (a {length:.1f} m walk at "
                        f"{speed:.1f} m/s) but the generator's window is {cfg.max_seconds:.1f} s: "
                        "pass a start= closer to the target")
    pelvis, yaw = track.arrays()
    walk = next(p for p in track.phases if p[0] == "walk")
    goal_frame = walk[2]
    anchor = 0 if grounding.action == "stand up" else len(pelvis) - 1
    return Plan(fps, pelvis, yaw, path, pelvis[0, :2].copy(), float(yaw[0]),
                pelvis[goal_frame, :2].copy(), float(yaw[goal_frame]), anchor, track.phases,
                info)
