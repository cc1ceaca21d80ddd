"""hsi.planners (astar): every action's plan in the demo rooms is on free floor, ends where the
action needs it (on the seat, on the bed, facing the object), fits the window, and bad starts or
long plans are refused with the reason."""

from __future__ import annotations

import numpy as np
import pytest

from hsi.grounding import ground
from hsi.planners import PlanError, astar, grid_of
from hsi.synth.supports import scene_supports
from scenes.demo import demo_scene
from scenes.navigation import NoPathError

FPS = 20.0


@pytest.fixture(scope="module")
def rooms():
    return {n: demo_scene(f"demo:{n}") for n in ("living_room", "bedroom", "office")}


def _plan(scene, text, **kw):
    kw.setdefault("start_xy", None)
    return astar(scene, ground(scene, text), fps=FPS, seed=0, **kw)


def _walk_frames(plan):
    return [f for name, a, b in plan.phases if name == "walk" for f in range(a, b + 1)]


@pytest.mark.parametrize("room, text", [("living_room", "sit on the sofa"),
                                        ("bedroom", "lie on the bed"),
                                        ("office", "walk to the bookshelf facing the cabinet"),
                                        ("bedroom", "stand up from the chair")])
def test_walks_stay_on_free_floor_at_walking_speed(rooms, room, text):
    scene = rooms[room]
    plan = _plan(scene, text, max_seconds=9.8)
    grid = grid_of(scene)
    walk = plan.pelvis[_walk_frames(plan)]
    assert grid.is_free(walk[:, :2]).all()
    speed = np.linalg.norm(np.diff(plan.pelvis[:, :2], axis=0), axis=1) * FPS
    assert speed[_walk_frames(plan)[:-1]].max() <= 1.6 + 1e-6 and plan.frames / FPS <= 9.8
    assert speed.max() < 1.2   # the moves onto seats and beds are slower than the walk
    assert np.allclose(walk[:, 2], 0.92)
    np.testing.assert_allclose(plan.pelvis[0, :2], plan.start_xy)


def test_sit_ends_seated_facing_away_from_the_seat(rooms):
    scene = rooms["living_room"]
    plan = _plan(scene, "sit on the sofa", start_xy=[2.2, -1.4])
    seat = min((s for s in scene_supports(scene, "sit") if s.instance_id == 2),
               key=lambda s: np.linalg.norm(s.centre - plan.goal_xy))
    end = plan.pelvis[-1]
    local = seat.to_local(end[:2])                           # on the seat, 0.2 m from its front
    assert local[1] == pytest.approx(seat.half[1] - 0.2) and abs(local[0]) <= seat.half[0]
    assert end[2] == pytest.approx(seat.height + 0.13)
    facing = np.array([-np.sin(plan.yaw[-1]), np.cos(plan.yaw[-1])])
    assert facing @ seat.facing > 0.999                      # seated, looking the seat's way
    assert [p[0] for p in plan.phases] == ["walk", "turn", "sit down", "hold"]
    assert plan.anchor == plan.frames - 1


def test_lie_ends_on_the_bed_along_it(rooms):
    scene = rooms["bedroom"]
    plan = _plan(scene, "lie down on the bed")
    bed = next(s for s in scene_supports(scene, "lie") if s.instance_id == 2)
    end = plan.pelvis[-1]
    assert np.all(np.abs(bed.to_local(end[:2])) <= bed.half + 1e-6)     # over the mattress
    assert end[2] == pytest.approx(bed.height + 0.10)
    facing = np.array([-np.sin(plan.yaw[-1]), np.cos(plan.yaw[-1])])
    assert abs(facing @ bed.facing) > 0.999                  # the body along the bed


def test_stand_up_starts_seated_and_walks_away(rooms):
    scene = rooms["bedroom"]
    plan = _plan(scene, "get up from the chair")
    seat = next(s for s in scene_supports(scene, "sit") if s.instance_id == 7)
    assert plan.anchor == 0
    assert np.all(np.abs(seat.to_local(plan.pelvis[0, :2])) <= seat.half + 1e-6)
    assert plan.pelvis[0, 2] == pytest.approx(seat.height + 0.13)
    assert plan.pelvis[-1, 2] == pytest.approx(0.92)
    assert np.linalg.norm(plan.pelvis[-1, :2] - seat.centre) > 1.0


def test_default_start_is_seeded_and_reachable(rooms):
    scene = rooms["office"]
    a, b = (astar(scene, ground(scene, "sit on the armchair"), start_xy=None, fps=FPS,
                  seed=s) for s in (0, 0))
    c = astar(scene, ground(scene, "sit on the armchair"), start_xy=None, fps=FPS, seed=5)
    np.testing.assert_array_equal(a.start_xy, b.start_xy)
    assert not np.allclose(a.start_xy, c.start_xy)
    d = np.linalg.norm(a.start_xy - a.goal_xy)
    assert 2.0 - 0.05 <= d <= 3.5 + 0.05


def test_bad_starts_and_long_plans_are_refused(rooms):
    scene = rooms["living_room"]
    sofa = scene.instance(2).obb.centre[:2]
    with pytest.raises(NoPathError, match="start .* is not free floor") as err:
        _plan(scene, "walk to the bookshelf", start_xy=sofa)
    assert err.value.blocked == "start"
    with pytest.raises(NoPathError, match="not free floor"):
        _plan(scene, "walk to the bookshelf", start_xy=[40.0, 0.0])   # outside the room
    with pytest.raises(PlanError, match=r"takes .* s .* window is 2\.0 s: pass a start"):
        _plan(scene, "sit on the sofa", start_xy=[2.2, -1.4], max_seconds=2.0)
    with pytest.raises(PlanError, match="options: speed, max_speed"):
        _plan(scene, "sit on the sofa", sped=2)
    with pytest.raises(PlanError, match="speed=5.0"):
        _plan(scene, "sit on the sofa", speed=5.0)


def test_a_long_plan_walks_faster_to_fit_the_window(rooms):
    scene = rooms["living_room"]
    slow = _plan(scene, "sit on the sofa", start_xy=[2.2, -1.4])
    fitted = _plan(scene, "sit on the sofa", start_xy=[2.2, -1.4],
                   max_seconds=slow.frames / FPS - 0.5)
    assert fitted.frames / FPS <= slow.frames / FPS - 0.5
    assert fitted.info["speed_ms"] > 1.1
