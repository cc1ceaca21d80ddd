"""The built-in `scene_loader` plugins: the loaders of `scenes.loaders.BUILTIN_LOADERS`, each
registered by name with the forms it declares (so auto dispatch over the registry sees them as
`scenes.loaders.load_scene` does). "auto" itself is `hsi.plugins`' dispatch over the whole
registry."""

from __future__ import annotations

from typing import Any

from hsi.registry import register
from scenes.loaders import BUILTIN_LOADERS, SceneLoader

BUILTIN_NAMES = tuple(x.name for x in BUILTIN_LOADERS)


def _plugin(loader: SceneLoader) -> Any:
    def load(source: str, **options: Any) -> Any:
        return loader.load(source, **options)

    load.__name__ = load.__qualname__ = f"load_{loader.name}"
    load.__doc__ = f"The built-in {loader.name!r} scene loader ({', '.join(loader.forms())})."
    load.prefixes, load.suffixes = loader.prefixes, loader.suffixes  # type: ignore[attr-defined]
    load.folders, load.folder_form = loader.folders, loader.folder_form  # type: ignore[attr-defined]
    return load


for _loader in BUILTIN_LOADERS:
    register("scene_loader", _loader.name, _plugin(_loader))
