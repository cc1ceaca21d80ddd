"""Occupancy grid, A* planning (scenes.navigation) and approach poses (scenes.approach) on
box-built rooms."""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest
import trimesh
from scipy.spatial import ConvexHull

from scenes.approach import approach_pose, heading, yaw_of
from scenes.demo import demo_scene
from scenes.navigation import (
    NavigationConfig,
    NavigationError,
    NoPathError,
    OccupancyGrid,
    path_length,
    plan_path,
    resample_path,
)
from scenes.scene import Scene

MARGIN = 0.2


def _box(lo, hi) -> trimesh.Trimesh:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    mesh = trimesh.creation.box(extents=hi - lo)
    mesh.apply_translation((lo + hi) / 2)
    return mesh


def _room(parts: list[tuple[str, tuple]], size: float = 6.0, meta: dict | None = None) -> Scene:
    """A size x size m room centred at 0: floor slab, four 2.5 m walls, and `parts` given as
    (label, (lo, hi)) boxes; instance ids follow the order floor, 4 walls, parts."""
    h, t = size / 2, 0.1
    boxes = [("floor", ([-h, -h, -0.05], [h, h, 0.0])),
             ("wall", ([-h - t, -h - t, 0], [h + t, -h, 2.5])),
             ("wall", ([-h - t, h, 0], [h + t, h + t, 2.5])),
             ("wall", ([-h - t, -h, 0], [-h, h, 2.5])),
             ("wall", ([h, -h, 0], [h + t, h, 2.5]))] + parts
    meshes = [_box(*b) for _, b in boxes]
    faces, offset = [], 0
    for (label, _), mesh in zip(boxes, meshes, strict=True):
        faces.append((label, np.arange(offset, offset + len(mesh.faces))))
        offset += len(mesh.faces)
    return Scene(trimesh.util.concatenate(meshes), faces, name="nav-test", meta=meta)


def _box_distance(xy: np.ndarray, lo, hi) -> np.ndarray:
    """Distance in xy from points `(N, 2)` to an axis-aligned box's footprint."""
    gap = np.maximum(np.maximum(np.asarray(lo)[:2] - xy, xy - np.asarray(hi)[:2]), 0.0)
    return np.linalg.norm(gap, axis=1)


TABLE = ("table", ([1.025, -0.475, 0.0], [2.025, 0.475, 0.75]))
FURNITURE = [TABLE,
             ("cabinet", ([-2.9, 1.5, 0.0], [-2.3, 2.9, 1.9])),
             ("sofa", ([-1.0, -2.9, 0.0], [1.0, -2.0, 0.85])),
             ("chair", ([-1.5, 0.5, 0.0], [-1.0, 1.0, 0.9])),
             ("rug", ([-0.5, 1.0, 0.0], [0.5, 2.0, 0.02])),     # below the band: walkable
             ("lamp", ([1.0, 2.0, 1.8], [1.4, 2.4, 2.2]))]      # above the band: walkable


@pytest.fixture(scope="module")
def furnished() -> tuple[Scene, OccupancyGrid]:
    scene = _room(FURNITURE)
    return scene, OccupancyGrid.from_scene(scene, resolution=0.05, margin=MARGIN)


def test_config_default_yaml_matches_dataclass() -> None:
    assert NavigationConfig.load("default") == NavigationConfig()
    cfg = NavigationConfig.load({"margin": 0.25, "z_band": [0.2, 1.8]})
    assert cfg.margin == 0.25 and cfg.z_band == [0.2, 1.8]
    with pytest.raises(NavigationError, match="unknown navigation config keys"):
        NavigationConfig.load({"radius": 0.2})
    with pytest.raises(NavigationError, match="z_band"):
        NavigationConfig(z_band=[1.0, 0.5])
    with pytest.raises(NavigationError, match="not found"):
        NavigationConfig.load("no-such-config")


def test_config_is_a_hydra_structured_schema() -> None:
    from omegaconf import OmegaConf

    from msq_hsi.paths import config_dir

    schema = OmegaConf.structured(NavigationConfig)
    merged = OmegaConf.merge(schema, OmegaConf.load(config_dir() / "navigation" / "default.yaml"),
                             OmegaConf.from_dotlist(["margin=0.25"]))
    cfg = OmegaConf.to_object(merged)
    assert isinstance(cfg, NavigationConfig) and cfg.margin == 0.25
    assert cfg.z_band == NavigationConfig().z_band


def test_grid_cells_by_hand(furnished) -> None:
    _, grid = furnished
    assert grid.resolution == 0.05 and grid.shape == (122, 122)
    np.testing.assert_allclose(grid.origin, [-3.05, -3.05])
    # the table's edge at x = 1.025: a cell centre 0.1 m out is blocked, 0.3 m out is free
    assert not grid.is_free([[0.925, 0.0]])[0] and grid.is_free([[0.725, 0.0]])[0]
    # its edge at y = 0.475, the same in y
    assert not grid.is_free([[1.525, 0.575]])[0] and grid.is_free([[1.525, 0.775]])[0]
    # inside the table an obstacle; the rug (z <= 0.02) and the lamp (z >= 1.8) are not
    iy, ix = grid.cell_of(np.array([1.5, 0.0]))
    assert grid.obstacle[iy, ix]
    assert grid.is_free([[0.0, 1.5], [1.2, 2.2]]).all()
    # next to the walls (room edge at +-3) and outside the room: blocked
    assert not grid.is_free([[2.875, 0.0], [3.2, 0.0], [0.0, -2.9]]).any()
    assert grid.is_free([[2.675, -1.0]])[0]
    # the clearance field is the distance to the nearest obstacle cell centre
    np.testing.assert_allclose(grid.clearance_at(np.array([[0.725, 0.0], [0.925, 0.0]])),
                               [0.3, 0.1], atol=1e-12)


def test_no_floor_is_an_error() -> None:
    mesh = _box([0, 0, 0.5], [1, 1, 1.5])
    with pytest.raises(NavigationError, match="no floor"):
        OccupancyGrid.from_scene(Scene(mesh, [("box", np.arange(len(mesh.faces)))]))
    with pytest.raises(NavigationError, match="resolution must be positive"):
        OccupancyGrid.from_scene(_room([]), resolution=-0.05)


def _octile_graph(free: np.ndarray) -> nx.Graph:
    graph = nx.Graph()
    h, w = free.shape
    for y, x in np.argwhere(free):
        for dy, dx in ((0, 1), (1, 0), (1, 1), (1, -1)):
            ny, nx_ = y + dy, x + dx
            if not (0 <= ny < h and 0 <= nx_ < w) or not free[ny, nx_]:
                continue
            if dy and dx and not (free[y, nx_] and free[ny, x]):
                continue
            graph.add_edge((y, x), (ny, nx_), weight=math.hypot(dy, dx))
    return graph


GAP_WALLS = [("wall", ([-3.0, -0.05, 0.0], [-1.0, 0.05, 2.5])),
             ("wall", ([1.0, -0.05, 0.0], [3.0, 0.05, 2.5]))]


def test_astar_is_optimal_on_the_grid() -> None:
    grid = OccupancyGrid.from_scene(_room(GAP_WALLS), margin=MARGIN)
    start, goal = grid.centre_of(np.array([20, 30])), grid.centre_of(np.array([100, 40]))
    raw = plan_path(grid, start, goal, smooth=False, spacing=None)
    reference = nx.astar_path_length(_octile_graph(grid.free), (20, 30), (100, 40),
                                     heuristic=None, weight="weight")
    assert path_length(raw) == pytest.approx(reference * grid.resolution, rel=1e-9)
    cells = grid.cell_of(raw)
    assert np.abs(np.diff(cells, axis=0)).max() == 1  # 8-connected steps


def _around_corners(start, goal, corners, radius: float) -> float:
    """Taut-string length from start to goal around discs of `radius` at `corners` (the hull
    chain: start, goal and the discs in convex position)."""
    ang = np.linspace(0, 2 * np.pi, 4096, endpoint=False)
    disc = radius * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    pts = np.concatenate([[start, goal]] + [c + disc for c in corners])
    return ConvexHull(pts).area - float(np.linalg.norm(np.subtract(goal, start)))


def test_smoothed_path_is_near_the_analytic_shortest() -> None:
    grid = OccupancyGrid.from_scene(_room(GAP_WALLS), margin=MARGIN)
    start, goal = np.array([-2.0, -2.0]), np.array([-2.0, 2.0])
    path = plan_path(grid, start, goal, spacing=0.05)
    np.testing.assert_allclose(path[[0, -1]], [start, goal])
    corners = np.array([[-1.0, -0.05], [-1.0, 0.05]])
    # the grid keeps cell centres `threshold` from obstacle cells: that is the analytic radius
    analytic = _around_corners(start, goal, corners, grid.threshold)
    assert abs(path_length(path) - analytic) / analytic < 0.01
    assert path_length(path) > _around_corners(start, goal, corners, MARGIN)
    walls = [b for _, b in GAP_WALLS]
    assert min(_box_distance(path, lo, hi).min() for lo, hi in walls) >= MARGIN
    # the straight line through the gap when it is free
    straight = plan_path(grid, [-0.5, -2.0], [0.5, 2.0], spacing=None)
    assert len(straight) == 2


def test_paths_avoid_furniture(furnished) -> None:
    _, grid = furnished
    rng = np.random.default_rng(0)
    free = grid.centre_of(np.argwhere(grid.free))
    boxes = [b for label, b in FURNITURE if label not in ("rug", "lamp")]
    for _ in range(25):
        a, b = free[rng.choice(len(free), 2, replace=False)]
        path = plan_path(grid, a, b, spacing=0.02)
        assert grid.is_free(path).all()
        for lo, hi in boxes:
            assert _box_distance(path, lo, hi).min() >= MARGIN


def test_no_path_errors() -> None:
    pen = [("wall", ([1.0, 1.0, 0.0], [2.6, 1.1, 2.0])),  # a closed 1.6 m pen, 0.1 m walls
           ("wall", ([1.0, 2.5, 0.0], [2.6, 2.6, 2.0])),
           ("wall", ([1.0, 1.1, 0.0], [1.1, 2.5, 2.0])),
           ("wall", ([2.5, 1.1, 0.0], [2.6, 2.5, 2.0])), TABLE]
    grid = OccupancyGrid.from_scene(_room(pen), margin=MARGIN)
    assert grid.is_free([[1.8, 1.8]])[0]  # free inside the pen, but enclosed
    with pytest.raises(NoPathError, match="not reachable") as err:
        plan_path(grid, [-2.0, -2.0], [1.8, 1.8])
    assert err.value.blocked is None
    with pytest.raises(NoPathError, match=r"goal \(1.50, 0.00\) is blocked") as err:
        plan_path(grid, [-2.0, -2.0], [1.5, 0.0])
    assert err.value.blocked == "goal"
    with pytest.raises(NoPathError, match="start") as err:
        plan_path(grid, [9.0, 0.0], [-2.0, -2.0])
    assert err.value.blocked == "start"
    # from inside the pen, no spot next to the table (outside it) is reachable
    scene = _room(pen)
    with pytest.raises(NavigationError, match="reachable from the start"):
        approach_pose(scene, 9, "stand", grid, start_xy=[1.8, 1.8], search=0.3)  # the table


def test_resample_spacing() -> None:
    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.55]])
    out = resample_path(path, 0.1)
    assert len(out) == 17  # 1.55 m in 16 equal arc-length steps of 0.096875 m
    np.testing.assert_allclose(out[:11, 0], np.arange(11) * 0.096875)
    np.testing.assert_allclose(out[11:, 1], np.arange(1, 7) * 0.096875 - 0.03125 + 0.0)
    np.testing.assert_allclose(out[[0, -1]], path[[0, -1]])
    assert np.linalg.norm(np.diff(out, axis=0), axis=1).max() <= 0.1


def test_yaw_convention() -> None:
    np.testing.assert_allclose(heading(0.0), [0.0, 1.0], atol=1e-12)  # yaw 0 faces +y
    np.testing.assert_allclose(heading(np.pi / 2), [-1.0, 0.0], atol=1e-12)  # counter-clockwise
    assert yaw_of(heading(0.3)) == pytest.approx(0.3)


def _check_pose(scene: Scene, grid: OccupancyGrid, inst_id: int, mode: str, xy, yaw) -> float:
    box = scene.instance(inst_id).obb
    assert not box.contains(np.array([[*xy, 0.5]]))[0]
    assert grid.is_free(np.asarray(xy)[None])[0]
    to_centre = box.centre[:2] - xy
    cos = heading(yaw) @ to_centre / np.linalg.norm(to_centre)
    assert np.degrees(np.arccos(np.clip(cos, -1, 1))) < 10
    lo, hi = scene.instance(inst_id).aabb[:, :2]
    return float(_box_distance(np.asarray(xy)[None], lo, hi)[0])


def test_approach_poses(furnished) -> None:
    scene, grid = furnished
    cfg = NavigationConfig()
    for label in ("table", "cabinet", "sofa", "chair"):
        inst = scene.instances_by_label(label)[0]
        xy, yaw = approach_pose(scene, inst.id, "stand", grid)
        gap = _check_pose(scene, grid, inst.id, "stand", xy, yaw)
        assert cfg.stand_distance - 0.1 - 1e-9 <= gap <= cfg.stand_distance + 0.1 + 1e-9
        xy, yaw = approach_pose(scene, inst.id, "sit", grid)
        gap = _check_pose(scene, grid, inst.id, "sit", xy, yaw)
        assert cfg.sit_distance - 1e-9 <= gap <= cfg.sit_distance + 0.1 + 1e-9
    # the sofa stands against the wall: its free side is +y
    sofa = scene.instances_by_label("sofa")[0]
    xy, _ = approach_pose(scene, sofa.id, "sit", grid)
    assert xy[1] == pytest.approx(-2.0 + cfg.sit_distance)


def test_sit_uses_the_layout_front() -> None:
    chair = ("chair", ([-0.25, -0.25, 0.0], [0.25, 0.25, 0.9]))
    chair_id = 5
    for yaw, front in ((0.0, [0, 1]), (np.pi / 2, [-1, 0]), (np.pi, [0, -1])):
        meta = {"objects": {str(chair_id): {"footprint": {"yaw_rad": yaw}}}}
        scene = _room([chair], meta=meta)
        grid = OccupancyGrid.from_scene(scene, margin=MARGIN)
        xy, pose_yaw = approach_pose(scene, chair_id, "sit", grid)
        np.testing.assert_allclose(xy, np.multiply(front, 0.25 + 0.35), atol=1e-9)
        np.testing.assert_allclose(heading(pose_yaw), -np.asarray(front, float), atol=1e-9)
    # tucked under a table (front +y blocked): the free spot nearest to the ideal one, facing it
    table = ("table", ([-0.7, 0.3, 0.0], [0.7, 1.1, 0.75]))
    scene = _room([chair, table], meta={"objects": {str(chair_id): {"footprint": {"yaw_rad": 0}}}})
    grid = OccupancyGrid.from_scene(scene, margin=MARGIN)
    ideal = np.array([0.0, 0.6])
    assert not grid.is_free(ideal[None])[0]
    xy, pose_yaw = approach_pose(scene, chair_id, "sit", grid)
    assert grid.is_free(xy[None])[0] and np.linalg.norm(xy - ideal) <= 1.0
    np.testing.assert_allclose(heading(pose_yaw), -xy / np.linalg.norm(xy), atol=1e-9)
    with pytest.raises(NavigationError, match="no free sit spot within 0.1 m"):
        approach_pose(scene, chair_id, "sit", grid, search=0.1)


def test_demo_room_every_object_is_reachable() -> None:
    scene = demo_scene("demo:living_room")
    grid = OccupancyGrid.from_scene(scene)
    centre = grid.nearest_free(scene.bounds[:, :2].mean(axis=0))
    floor_ids = {i.id for i in scene.instances if i.nyu40 in (1, 2)}  # not walls nor the floor
    targets = [i for i in scene.instances if i.id not in floor_ids and i.aabb[1, 2] > 0.3]
    assert targets
    for inst in targets:
        seats = [s for s in scene.meta["objects"][str(inst.id)]["supports"] if s["action"] == "sit"]
        for mode in ("stand", "sit") if seats else ("stand",):
            xy, yaw = approach_pose(scene, inst.id, mode, grid, start_xy=centre)
            assert not inst.obb.contains(np.array([[*xy, 0.5]]))[0]
            path = plan_path(grid, centre, xy)
            assert grid.is_free(path).all()
            np.testing.assert_allclose(path[-1], xy)


