"""Procedural walking: quality on every motion, path following, start/stop, seeds, realism."""

from __future__ import annotations

import numpy as np
import pytest

from hsi.synth.parametric_body import BodyShape, reach_violation
from hsi.synth.quality import check_motion, gait_metrics
from hsi.synth.walk import (
    WalkStyle,
    plan_footsteps,
    smooth_path,
    synth_idle,
    synth_walk,
    walk_tracks,
)
from scenes.navigation import OccupancyGrid, plan_path

PATHS = {
    "straight": np.array([[0.0, 0.0], [1.0, 4.0]]),
    "curve": np.array([[0.0, 0.0], [0.0, 2.0], [1.5, 3.5], [3.0, 3.5]]),
    "corner": np.array([[0.0, 0.0], [0.0, 2.0], [2.0, 2.0]]),
    "zigzag": np.array([[0.0, 0.0], [1.0, 1.0], [0.0, 2.0], [1.0, 3.0]]),
    "short": np.array([[0.0, 0.0], [0.0, 0.6]]),
}


def _astar_path() -> np.ndarray:
    """A* around a wall in an 6 x 5 m room (0.05 m cells)."""
    obstacle = np.zeros((100, 120), bool)
    obstacle[[0, -1], :] = obstacle[:, [0, -1]] = True
    obstacle[:70, 55:60] = True  # a wall from the bottom, leaving a gap at the top
    grid = OccupancyGrid(obstacle=obstacle, origin=np.zeros(2), resolution=0.05, margin=0.25)
    return plan_path(grid, np.array([1.0, 1.0]), np.array([5.0, 1.0]))


def _distance_to_polyline(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    a, b = line[:-1], line[1:]
    ab = b - a
    t = np.clip(np.einsum("psd,sd->ps", points[:, None] - a, ab) / np.sum(ab * ab, 1), 0, 1)
    nearest = a + t[..., None] * ab
    return np.linalg.norm(points[:, None] - nearest, axis=-1).min(axis=1)


@pytest.fixture(scope="module")
def walks():
    out = []
    paths = dict(PATHS, astar=_astar_path())
    for seed in range(3):
        for name, path in paths.items():
            rng = np.random.default_rng([seed, len(out)])
            shape = BodyShape.sample(rng)
            out.append((name, seed, path, shape, synth_walk(path, shape, rng)))
    return out


def test_quality_on_every_walk(walks):
    for name, seed, _, _, m in walks:
        report = check_motion(m.joints, m.fps, foot_heights=m.meta["foot_heights"],
                              require_contacts=True)
        assert report.passed, f"{name} seed {seed}: {report.summary()}"


def test_follows_the_path_and_reaches_the_goal(walks):
    for name, seed, path, _, m in walks:
        pelvis = m.joints[:, 0, :2].astype(np.float64)
        dist = _distance_to_polyline(pelvis, path)
        assert dist.max() < 0.15, f"{name} seed {seed}: {dist.max():.3f} m off the path"
        assert np.linalg.norm(pelvis[0] - path[0]) < 0.05
        assert np.linalg.norm(pelvis[-1] - path[-1]) < 0.08
        feet = m.joints[-1, [7, 8]].astype(np.float64)  # feet together, side by side
        assert np.linalg.norm(feet[0] - feet[1]) < 0.3


def test_starts_and_stops_at_rest(walks):
    for name, seed, _, _, m in walks:
        v = np.linalg.norm(np.diff(m.joints.astype(np.float64), axis=0), axis=-1) * m.fps
        assert v[:3].max() < 0.05 and v[-3:].max() < 0.05, f"{name} seed {seed}"
        pelvis_v = v[:, 0]
        assert pelvis_v.max() > 0.3 or name == "short"


def test_legs_always_reach_their_targets():
    rng = np.random.default_rng(5)
    shape = BodyShape.sample(rng)
    for path in PATHS.values():
        tracks, steps = walk_tracks(path, shape, WalkStyle.sample(rng, shape))
        assert reach_violation(shape, tracks).max() == 0.0
        assert [s.foot for s in steps[:-1]] == [(steps[0].foot + i) % 2
                                                for i in range(len(steps) - 1)]


def test_footsteps_alternate_and_shorten_in_turns():
    shape = BodyShape.from_height(1.75)
    style = WalkStyle()
    initial, steps, step0 = plan_footsteps(smooth_path(PATHS["corner"]), shape, style)
    assert len(initial) == 2 and steps[-1].length == 0.0  # the closing step
    lengths = [np.linalg.norm(b.xy - a.xy) for a, b in zip(steps[:-2], steps[1:-1], strict=True)]
    assert min(lengths) < 0.8 * max(lengths)
    assert all(b.time > a.time for a, b in zip(steps[:-1], steps[1:], strict=True))
    width = np.linalg.norm(steps[-1].xy - steps[-2].xy)
    assert width == pytest.approx(style.stance_width, abs=0.02)


def test_seeds_reproduce_and_vary():
    path = PATHS["curve"]

    def walk(seed):
        rng = np.random.default_rng(seed)
        return synth_walk(path, BodyShape.sample(rng), rng)

    a, b, c = walk(7), walk(7), walk(8)
    np.testing.assert_array_equal(a.joints, b.joints)
    assert a.meta == b.meta
    assert a.joints.shape != c.joints.shape or np.abs(a.joints - c.joints).max() > 0.01
    assert a.fps == 30.0 and a.meta["action"] == "walk"


def test_explicit_speed_changes_cadence_and_stride():
    shape = BodyShape.from_height(1.75)
    path = np.array([[0.0, 0.0], [0.0, 8.0]])
    figures = []
    for speed in (0.8, 1.3):
        m = synth_walk(path, shape, np.random.default_rng(0), speed=speed)
        figures.append(gait_metrics(m.joints, m.fps, foot_heights=m.meta["foot_heights"]))
    slow, fast = figures
    assert fast["speed"] > slow["speed"] + 0.3
    assert fast["cadence"] > slow["cadence"] and fast["step_length"] > slow["step_length"]
    assert 100 <= fast["cadence"] <= 130  # the published 100-120 steps/min near 1.3 m/s, +-10


def test_idle_stands_still():
    rng = np.random.default_rng(0)
    shape = BodyShape.sample(rng)
    m = synth_idle(3.0, shape, rng, xy=(1.0, 2.0), yaw=0.5)
    assert len(m) == 91
    feet = m.joints[:, [7, 8, 10, 11]]
    assert np.ptp(feet, axis=0).max() < 1e-5
    assert np.ptp(m.joints[:, 0, :2], axis=0).max() > 0.005  # weight shifts
    report = check_motion(m.joints, m.fps, foot_heights=m.meta["foot_heights"],
                          require_contacts=True)
    assert report.passed, report.summary()


def test_realism_against_cmu_takes(cmu_dir):
    """The synthetic medians land within the range of the two real walking takes."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "tools"))
    from bench_synth_realism import WALK_METRICS, real_walk, synthetic_walks

    real = []
    for take in ("131_01", "131_02"):
        m = real_walk(cmu_dir, take)
        real.append(gait_metrics(m.joints, m.fps))
    synth = [gait_metrics(m.joints, m.fps, foot_heights=m.meta["foot_heights"])
             for m in synthetic_walks(9, seed=0)]
    for key, *_ in WALK_METRICS:
        lo, hi = sorted(r[key] for r in real)
        med = float(np.median([s[key] for s in synth]))
        slack = 0.05 * (hi - lo)
        assert lo - slack <= med <= hi + slack, f"{key}: {med:.3f} outside [{lo:.3f}, {hi:.3f}]"


# -- A* paths to the seats of the demo rooms (regression: planted feet on planned paths) --------
DEMO_ROOMS = ("demo:living_room", "demo:bedroom", "demo:office")
REPORTED_START = (1.5, -1.5)  # the living-room start of the planted-foot report (armchairs)


def _seat_ids(scene) -> list[int]:
    """Instances with a "sit" support in the layout record: every seat of the room."""
    objects = scene.meta.get("objects", {})
    return [inst.id for inst in scene.instances
            if any(s.get("action") == "sit"
                   for s in objects.get(str(inst.id), {}).get("supports") or [])]


@pytest.fixture(scope="module")
def seat_paths():
    """(room, seat id, start, A* path) to the sit approach pose of every seat of the three demo
    rooms, from the reported start (living room) and two seeded free cells per seat."""
    from scenes.approach import approach_pose
    from scenes.demo import demo_scene
    from scenes.navigation import NoPathError

    out = []
    rng = np.random.default_rng(2024)
    for room in DEMO_ROOMS:
        scene = demo_scene(room)
        grid = OccupancyGrid.from_scene(scene)
        free = np.argwhere(grid.free)
        seats = _seat_ids(scene)
        assert seats, room
        for seat in seats:
            goal, _ = approach_pose(scene, seat, mode="sit", grid=grid)
            starts = [np.array(REPORTED_START)] if room == "demo:living_room" else []
            while len(starts) < (3 if starts else 2):
                starts.append(grid.centre_of(free[rng.integers(len(free))]))
            for start in starts:
                try:
                    path = plan_path(grid, start, goal)
                except NoPathError:
                    continue  # a seeded cell in a pocket the seat is not reachable from
                out.append((room, seat, tuple(round(float(x), 2) for x in start), path))
    return out


def test_quality_on_astar_paths_to_every_seat(seat_paths):
    rooms = {room for room, *_ in seat_paths}
    assert rooms == set(DEMO_ROOMS) and len(seat_paths) >= 30
    failed = []
    for k, (room, seat, start, path) in enumerate(seat_paths):
        for seed in range(6):
            rng = np.random.default_rng([seed, k])
            shape = BodyShape.sample(rng)
            m = synth_walk(path, shape, rng)
            report = check_motion(m.joints, m.fps, foot_heights=m.meta["foot_heights"],
                                  require_contacts=True)
            if not report.passed:
                failed.append(f"{room} seat {seat} from {start} seed {seed}: {report.summary()}")
    assert not failed, f"{len(failed)} walks failed:\n" + "\n".join(failed[:10])


def test_reported_armchair_paths_over_many_bodies():
    """The report's case: (1.5, -1.5) to each armchair's sit approach pose in the living room,
    30 sampled bodies each (rng = default_rng(seed), as reported)."""
    from scenes.approach import approach_pose
    from scenes.demo import demo_scene

    scene = demo_scene("demo:living_room")
    grid = OccupancyGrid.from_scene(scene)
    armchairs = scene.instances_by_label("armchair")
    assert armchairs
    failed = []
    for inst in armchairs:
        goal, _ = approach_pose(scene, inst.id, mode="sit", grid=grid)
        path = plan_path(grid, np.array(REPORTED_START), goal)
        for seed in range(30):
            rng = np.random.default_rng(seed)
            shape = BodyShape.sample(rng)
            m = synth_walk(path, shape, rng)
            report = check_motion(m.joints, m.fps, foot_heights=m.meta["foot_heights"],
                                  require_contacts=True)
            if not report.passed:
                failed.append(f"armchair {inst.id} seed {seed}: {report.summary()}")
    assert not failed, f"{len(failed)} of {30 * len(armchairs)} failed:\n" + "\n".join(failed)
