"""The plugin registry: built-ins, decorator registration, entry points (faked), bad plugins."""

from __future__ import annotations

import importlib.metadata
import warnings

import numpy as np
import pytest
import trimesh

from hsi import plugins, registry
from hsi.registry import PluginError, PluginWarning, Registry
from scenes.scannet import write_scannet
from scenes.scene import Scene


class FakeEntryPoint:
    def __init__(self, name: str, obj=None, error: Exception | None = None) -> None:
        self.name, self.value, self._obj, self._error = name, f"fake_pkg:{name}", obj, error
        self.loads = 0

    def load(self):
        self.loads += 1
        if self._error is not None:
            raise self._error
        return self._obj


@pytest.fixture()
def fake_eps(monkeypatch):
    eps: list[FakeEntryPoint] = []
    calls = []

    def entry_points(*, group: str):
        calls.append(group)
        return [e for e in eps if group == registry.ENTRY_POINT_GROUP]

    monkeypatch.setattr(importlib.metadata, "entry_points", entry_points)
    return eps, calls


def test_register_get_available():
    reg = Registry(group="msq_hsi.test_none")

    @reg.register("scorer", "zero")
    def zero(joints, scene):
        return {"zero": 0.0}

    assert reg.get("scorer", "zero") is zero
    assert reg.available("scorer") == ["zero"] and reg.available("planner") == []
    reg.register("scorer", "zero", zero)  # the same object again is fine
    with pytest.raises(PluginError, match="already registered"):
        reg.register("scorer", "zero", lambda j, s: {})
    reg.register("scorer", "zero", lambda j, s: {"one": 1}, replace=True)
    assert reg.get("scorer", "zero")(None, None) == {"one": 1}
    with pytest.raises(PluginError, match="unknown plugin kind 'scorers'.*scene_loader"):
        reg.get("scorers", "zero")
    with pytest.raises(PluginError, match="unknown scorer plugin 'nope'; available: zero"):
        reg.get("scorer", "nope")
    with pytest.raises(PluginError, match="callable"):
        reg.register("exporter", "bad", 3)


def test_entry_points_load_lazily_once(fake_eps):
    eps, calls = fake_eps
    good = FakeEntryPoint("planner.straight", obj=lambda scene, goal: "path")
    eps += [good,
            FakeEntryPoint("planner.broken", error=ImportError("no module named fake_dep")),
            FakeEntryPoint("exporter.notcallable", obj=42),
            FakeEntryPoint("nodot"), FakeEntryPoint("painter.x", obj=print)]
    reg = Registry()
    with pytest.warns(PluginWarning) as record:
        names = reg.available("planner")
    assert names == ["broken", "straight"] and good.loads == 0  # listed, not imported
    text = " ".join(str(w.message) for w in record)
    assert "'nodot'" in text and "unknown kind 'painter'" in text
    assert reg.get("planner", "straight")(None, None) == "path"
    assert reg.get("planner", "straight") is reg.get("planner", "straight") and good.loads == 1
    with pytest.warns(PluginWarning, match="'planner.broken'.*fake_dep"), \
            pytest.raises(PluginError, match="failed to load"):
        reg.get("planner", "broken")
    assert reg.available("planner") == ["straight"]  # the registry keeps working
    with pytest.warns(PluginWarning, match="'exporter.notcallable'.*not a callable"), \
            pytest.raises(PluginError):
        reg.get("exporter", "notcallable")
    assert calls == [registry.ENTRY_POINT_GROUP]  # entry points listed once


def test_builtins_win_over_entry_points(fake_eps):
    eps, _ = fake_eps
    eps.append(FakeEntryPoint("scene_loader.mesh", obj=lambda p: "hijacked"))
    reg = Registry()
    builtin = reg.register("scene_loader", "mesh", lambda p: "builtin")
    with pytest.warns(PluginWarning, match="built-in"):
        assert reg.get("scene_loader", "mesh") is builtin


def test_builtin_scene_loaders(tmp_path):
    assert {"auto", "demo", "layout", "mesh", "npz", "scannet"} <= set(
        plugins.available("scene_loader"))
    mesh = trimesh.creation.box(extents=[1, 1, 2])
    path = tmp_path / "locker.ply"
    path.write_bytes(mesh.export(file_type="ply"))
    scene = plugins.get("scene_loader", "mesh")(path)
    assert scene.labels == ["locker"] and scene.bounds[0, 2] == 0.0
    floor = trimesh.creation.box(extents=[2, 2, 0.1])
    both = trimesh.util.concatenate([floor, mesh])
    room = Scene(both, [("floor", np.arange(12)), ("locker", np.arange(12, 24))])
    write_scannet(room, tmp_path / "scene0005_00", "scene0005_00")
    back = plugins.get("scene_loader", "scannet")(tmp_path / "scene0005_00")
    assert back.labels == ["floor", "locker"]
    assert plugins.load_scene(tmp_path / "scene0005_00").labels == ["floor", "locker"]
    assert plugins.load_scene(path, loader="mesh", label="box").labels == ["box"]


def test_real_entry_points_do_not_break():
    # whatever this environment has installed in the group, listing and lookups work
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PluginWarning)
        assert isinstance(Registry().available("scene_loader"), list)
        assert callable(plugins.get("scene_loader", "auto"))
        assert isinstance(plugins.available("scorer"), list)  # imports built-in scorers if any


def test_demo_loader_names(monkeypatch):
    import sys
    import types

    seen = []
    monkeypatch.setitem(sys.modules, "scenes.demo", types.SimpleNamespace(
        demo_scene=lambda name, **kw: seen.append(name) or name))
    assert plugins.get("scene_loader", "demo")("living_room") == "demo:living_room"
    assert plugins.load_scene("demo:living_room") == "demo:living_room"
    assert seen == ["demo:living_room"] * 2
