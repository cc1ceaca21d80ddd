"""The built-in demo rooms: fixed hand-made layouts of furniture primitives, so a demo scene is
the same bytes on every machine whatever real models are installed (`scenes.procedural`
re-exports these names).
"""

from __future__ import annotations

from typing import Any

from scenes import furniture
from scenes.layout import Door, Layout, PlacedObject, Room, build_scene
from scenes.scene import Scene, SceneError

# (kind, x, y, yaw deg, parameter overrides); parameters are the furniture defaults otherwise
_DEMOS: dict[str, tuple[Room, list[tuple[str, float, float, float, dict[str, Any]]]]] = {
    "living_room": (Room(6.0, 5.0, 2.7, 0.1, Door("east", -1.5)), [
        # seats keep >= 0.55 m of floor in front of them, so a body (radius 0.2 m plus the
        # planner's margin) can step in front of each seat and sit down
        ("sofa", -1.2, -2.03, 0, {"width": 2.0}),
        ("coffee_table", -1.0, -0.75, 0, {}),
        ("armchair", -2.5, -0.75, -90, {"color": [160, 60, 55]}),
        ("armchair", -1.0, 0.55, 180, {"color": [160, 60, 55]}),
        ("table", 1.5, 0.9, 0, {"width": 1.4, "depth": 0.85}),
        *[("chair", 1.5 + dx, 0.9 + sy * 0.745, 0 if sy < 0 else 180, {})
          for sy in (-1, 1) for dx in (-0.35, 0.35)],
        ("bookshelf", -1.6, 2.32, 180, {"book_seed": 7}),
        ("cabinet", -2.755, 1.3, -90, {}),
        ("stool", 2.6, 2.2, 0, {}),
    ]),
    "bedroom": (Room(4.5, 4.0, 2.6, 0.1, Door("south", -1.25)), [
        ("bed", 0.0, 0.95, 180, {}),
        ("nightstand", 1.055, 1.78, 180, {}),
        ("nightstand", -1.055, 1.78, 180, {}),
        ("wardrobe", -1.93, -0.35, -90, {}),
        ("desk", 1.1, -1.63, 0, {}),
        ("chair", 1.1, -1.0, 180, {}),
        ("bookshelf", 2.07, -0.1, 90, {"width": 0.9, "book_seed": 3}),
    ]),
    "office": (Room(5.0, 4.0, 2.7, 0.1, Door("east", 1.0)), [
        ("desk", -1.1, -1.63, 0, {"width": 1.4}),
        ("chair", -1.1, -0.97, 180, {}),
        ("desk", 0.7, -1.63, 0, {"width": 1.4}),
        ("chair", 0.7, -0.97, 180, {}),
        ("bookshelf", -0.2, 1.82, 180, {"book_seed": 11}),
        ("bookshelf", 1.0, 1.82, 180, {"book_seed": 12}),
        ("cabinet", 2.255, -1.3, 90, {}),
        ("sofa", -2.03, 0.7, -90, {"width": 1.8, "seats": 2}),
        ("armchair", -0.6, 0.7, 90, {}),
    ]),
}


class UnknownDemoSceneError(SceneError, KeyError):
    """A demo room name that is not built in: a ValueError (SceneError) for the command lines,
    and a KeyError for callers that look names up."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


def list_demo_scenes() -> list[str]:
    """Names of the built-in demo rooms ("demo:living_room", ...)."""
    return [f"demo:{k}" for k in _DEMOS]


def demo_layout(name: str) -> Layout:
    """The fixed layout of a demo room ("demo:living_room" or "living_room")."""
    key = name.removeprefix("demo:")
    if key not in _DEMOS:
        raise UnknownDemoSceneError(f"unknown demo scene {name!r}; the demo rooms are "
                                    f"{', '.join(list_demo_scenes())}")
    room, pieces = _DEMOS[key]
    objects = [PlacedObject(furniture.KINDS[k].label, (x, y), float(yaw), generator=k,
                            params=furniture.resolve_params(k, p)) for k, x, y, yaw, p in pieces]
    return Layout(room, objects, name=f"demo:{key}", meta={"source": "demo"})


def demo_scene(name: str = "demo:living_room") -> Scene:
    """A built-in demo room as a Scene, pure primitives: identical on every machine."""
    return build_scene(demo_layout(name))
