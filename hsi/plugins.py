"""Plugin lookup for every verb: `get(kind, name)`, `available(kind)`, `load_scene(source,
loader)`. The registry itself is `hsi.registry`; this module makes sure the built-ins of a kind
are registered (by importing the module that defines them) before it is asked, so `hsi score`
does not import torch to find a scorer, and no built-in module imports this one back.

Built-ins: scene_loader demo / scannet / npz / layout / mesh (`hsi.scene_loaders`) and "auto";
scorer proxy / humanise (`hsi.scoring.scorer`); exporter npz / bvh / glb / json (`hsi.export`);
planner astar (`hsi.planners`); generator control (`hsi.generators`) and scene
(`hsi.stage2.generator`); sampler_hook rerank / resample (`hsi.hooks`). Third-party plugins
come through the entry-point group `msq_hsi.plugins` (`hsi.registry`); an entry point is named
`<kind>.<name>`, e.g.

    [project.entry-points."msq_hsi.plugins"]
    "scene_loader.matterport" = "my_pkg.loaders:load_matterport"

Scene loading: `loader="auto"` asks every registered scene loader (third-party ones included)
what it declares it reads (`hsi.plugin_types.SceneLoaderPlugin`) and lets the one dispatcher,
`scenes.loaders.choose_loader`, pick the most specific; `loader=NAME` uses that loader.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

from hsi.registry import REGISTRY, PluginError
from scenes.loaders import SceneLoader, choose_loader


def _builtins(kind: str) -> None:
    """Import the module that registers the built-ins of `kind` (once; imports are cached)."""
    if kind == "scene_loader":
        import hsi.scene_loaders  # noqa: F401
    elif kind == "scorer":
        import hsi.scoring.scorer  # noqa: F401
    elif kind == "exporter":
        import hsi.export  # noqa: F401
    elif kind == "planner":
        import hsi.planners  # noqa: F401
    elif kind == "generator":
        import hsi.generators  # noqa: F401
        import hsi.stage2.generator  # noqa: F401
    elif kind == "sampler_hook":
        import hsi.hooks  # noqa: F401


def get(kind: str, name: str) -> Callable[..., Any]:
    """The plugin `name` of `kind`; `PluginError` lists the available ones when there is none
    (and names the error of a third-party plugin that failed to load)."""
    _builtins(kind)
    if kind == "scene_loader" and name == "auto":
        return _load_auto
    try:
        return REGISTRY.get(kind, name)
    except PluginError as err:
        if kind == "scene_loader" and "unknown" in str(err):
            raise PluginError(f"unknown scene_loader plugin {name!r}; available: "
                              f"{', '.join(available(kind))}") from None
        raise


def available(kind: str) -> list[str]:
    """Sorted names of the plugins of `kind` (built-ins and entry points; "auto" for scene
    loaders)."""
    _builtins(kind)
    names = REGISTRY.available(kind)
    return sorted([*names, "auto"]) if kind == "scene_loader" else names


def _load_auto(source: str, **options: Any) -> Any:
    """Any source a registered scene loader declares (the most specific match)."""
    return choose_loader(source, scene_loader_table()).load(str(source), **options)


def scene_loader_table() -> list[SceneLoader]:
    """Every registered scene loader that declares what it reads, built-ins first (a tie in
    `choose_loader` goes to the earlier one)."""
    _builtins("scene_loader")
    from hsi.scene_loaders import BUILTIN_NAMES

    loaded = REGISTRY.load_all("scene_loader")
    names = [n for n in BUILTIN_NAMES if n in loaded] + sorted(set(loaded) - set(BUILTIN_NAMES))
    table = []
    for name in names:
        fn = loaded[name]
        prefixes = tuple(getattr(fn, "prefixes", ()) or ())
        suffixes = tuple(getattr(fn, "suffixes", ()) or ())
        folders = getattr(fn, "folders", None)
        if prefixes or suffixes or folders is not None:
            table.append(SceneLoader(name, fn, prefixes=prefixes, suffixes=suffixes,
                                     folders=folders,
                                     folder_form=getattr(fn, "folder_form", "<folder>")))
    return table


def load_scene(source: str | os.PathLike, loader: str = "auto", **options: Any) -> Any:
    """A scene from `source` through the `scene_loader` plugin `loader` ("auto": the most
    specific declared match among all registered loaders). Options go to the loader."""
    try:
        fn = get("scene_loader", loader or "auto")
    except PluginError as err:
        raise PluginError(f"loader={loader!r}: {err}") from None
    return fn(str(source), **options)
