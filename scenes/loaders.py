"""Which loader reads which scene source: the one dispatcher of the project.

Each loader is a `SceneLoader`: a name, the function, and the forms it declares: name prefixes
("demo:"), file-name endings (".ply", "_vh_clean_2.ply"), and whether it takes folders (a test on
the folder). `choose_loader(source, loaders)` picks the most specific declaration that matches: a
prefix, else the longest matching ending, else a folder test; a tie goes to the earlier loader.
`load_scene` runs it with the built-in table `BUILTIN_LOADERS`; `hsi.plugins` runs the same
dispatcher over its registry, so a third-party `scene_loader` that declares ".e57" is reached by
every command that loads scenes.

Built-ins: "demo:<name>" (`scenes.demo.demo_scene`), a `.scene.npz` (`Scene.load`), a layout
`.json` (`scenes.layout.load_layout`), a ScanNet scene folder or its
`<scene>_vh_clean_2[.labels].ply` (`scenes.scannet.load_scannet`), mesh files
(`scenes.mesh_io.load_mesh`). Bad input: `FileNotFoundError` naming the file,
`UnknownFormatError` listing every declared form, and a `TypeError` naming options the chosen
loader does not take.
"""

from __future__ import annotations

import inspect
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from scenes.mesh_io import MESH_SUFFIXES, UnknownFormatError
from scenes.scene import Scene, SceneError


@dataclass(frozen=True)
class SceneLoader:
    """A loader and the sources it declares it reads (module docstring)."""

    name: str
    load: Callable[..., Scene]
    prefixes: tuple[str, ...] = ()
    suffixes: tuple[str, ...] = ()
    folders: Callable[[Path], bool] | None = None
    folder_form: str = "<folder>"      # the folders it takes, in words (error messages)

    def match(self, source: str | os.PathLike) -> int:
        """How specifically this loader claims `source`: 0 = not at all; a prefix beats any
        ending; a longer ending beats a shorter one; a folder test is the weakest claim."""
        text = str(source)
        if any(text.startswith(p) for p in self.prefixes):
            return 10_000
        path = Path(text)
        name = path.name.lower()
        if path.is_dir():
            return 1 if self.folders is not None and self.folders(path) else 0
        lengths = [len(s) for s in self.suffixes if name.endswith(s.lower())]
        return 1 + max(lengths) if lengths else 0

    def forms(self) -> list[str]:
        """The declared forms in words, for error messages."""
        out = [f"{p}<name>" for p in self.prefixes] + list(self.suffixes)
        return out + ([self.folder_form] if self.folders is not None else [])


def _demo(name: str, **options: Any) -> Scene:
    from scenes.demo import demo_scene

    name = str(name)
    return call_loader(demo_scene, name if name.startswith("demo:") else f"demo:{name}", options)


def _npz(path: str | os.PathLike, **options: Any) -> Scene:
    return call_loader(Scene.load, path, options)


def _layout(path: str | os.PathLike, **options: Any) -> Scene:
    from scenes.layout import load_layout

    return call_loader(load_layout, path, options)


def _scannet(path: str | os.PathLike, **options: Any) -> Scene:
    from scenes.scannet import load_scannet

    p = Path(path)
    if p.name.lower().endswith((".aggregation.json", ".segs.json")):
        p = p.parent  # an annotation file stands for its scene folder
    return call_loader(load_scannet, p, options)


def _is_scannet(folder: Path) -> bool:
    from scenes.scannet import is_scannet

    return is_scannet(folder)


def _mesh(path: str | os.PathLike, **options: Any) -> Scene:
    from scenes.mesh_io import load_mesh

    return call_loader(load_mesh, path, options)


BUILTIN_LOADERS: tuple[SceneLoader, ...] = (
    SceneLoader("demo", _demo, prefixes=("demo:",)),
    SceneLoader("scannet", _scannet, suffixes=("_vh_clean_2.ply", "_vh_clean_2.labels.ply",
                                               ".aggregation.json", ".segs.json"),
                folders=_is_scannet, folder_form="<ScanNet scene folder>"),
    SceneLoader("npz", _npz, suffixes=(".npz",)),
    SceneLoader("layout", _layout, suffixes=(".json",)),
    SceneLoader("mesh", _mesh, suffixes=MESH_SUFFIXES),
)


def supported_forms(loaders: Sequence[SceneLoader] = BUILTIN_LOADERS) -> list[str]:
    """Every declared form of `loaders`, once each, in table order."""
    return list(dict.fromkeys(f for loader in loaders for f in loader.forms()))


def choose_loader(source: str | os.PathLike, loaders: Sequence[SceneLoader] = BUILTIN_LOADERS
                  ) -> SceneLoader:
    """The loader of `loaders` that claims `source` most specifically (module docstring)."""
    text = str(source)
    if not any(text.startswith(p) for loader in loaders for p in loader.prefixes):
        path = Path(text)
        if not path.exists():
            raise FileNotFoundError(f"scene not found: {path}")
    scores = [loader.match(source) for loader in loaders]
    best = max(range(len(loaders)), key=lambda i: (scores[i], -i), default=None)
    if best is None or scores[best] == 0:
        path = Path(text)
        folders = [x.folder_form for x in loaders if x.folders is not None]
        what = (f"not a {' or '.join(f.strip('<>') for f in folders) or 'scene folder'} "
                "that a loader reads (a ScanNet scene folder holds <scene>_vh_clean_2.ply)"
                if path.is_dir() else f"unknown scene format {path.suffix or '(no suffix)'!r}")
        raise UnknownFormatError(f"{source}: {what}; supported: "
                                 f"{', '.join(supported_forms(loaders))}")
    return loaders[best]


def load_scene(source: str | os.PathLike, loader: str | None = None, *,
               loaders: Sequence[SceneLoader] = BUILTIN_LOADERS, **options: Any) -> Scene:
    """A `Scene` from any declared source; `loader` names one of `loaders` instead of choosing
    by the source's form. `options` go to the loader; ones it does not take are a `TypeError`."""
    if loader is None:
        chosen = choose_loader(source, loaders)
    else:
        named = {x.name: x for x in loaders}
        if loader not in named:
            raise UnknownFormatError(f"unknown scene loader {loader!r}; available: "
                                     f"{', '.join(named)}")
        chosen = named[loader]
    return chosen.load(source, **options)


class SceneOptionError(SceneError, TypeError):
    """Options a scene loader does not take: a TypeError (a wrong call) and a SceneError, so
    the command lines report it in one line."""


def call_loader(fn: Callable[..., Scene], source: Any, options: dict[str, Any]) -> Scene:
    """`fn(source, **options)`; options it has no parameter for are a TypeError that names
    them, the source and the options the loader takes."""
    params = list(inspect.signature(fn).parameters.values())
    if not any(p.kind is p.VAR_KEYWORD for p in params):
        takes = [p.name for p in params[1:] if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]
        if unknown := sorted(set(options) - set(takes)):
            name = f"{fn.__module__}.{fn.__qualname__}"
            raise SceneOptionError(f"load_scene({str(source)!r}): {name} does not take the "
                                   f"option(s) {unknown}; it takes {takes or 'no options'}")
    return fn(source, **options)
