"""The plugin registry (DESIGN.md "Scene-aware plugins"): `Registry`, the default `REGISTRY` and
the `register` decorator that built-in plugins use where they are defined.

Kinds: `scene_loader` (source -> Scene), `scorer` (motion + scene -> named figures),
`sampler_hook` (reranks or resamples candidates using the scene), `planner` (scene + grounded
instruction -> pelvis path), `exporter` (motion + scene -> files) and `generator` (a generation
job -> motions); the call signature of each is in `hsi.plugin_types`. Look plugins up through
`hsi.plugins` (`get`, `available`, `load_scene`): it makes sure the built-ins of a kind are
registered first. This module imports none of them, so the modules that define built-ins can
import it.

Third-party packages register through the entry-point group `msq_hsi.plugins`; an entry point is
named `<kind>.<name>` and loads a callable, e.g. in a plugin's pyproject.toml:

    [project.entry-points."msq_hsi.plugins"]
    "scene_loader.matterport" = "my_pkg.loaders:load_matterport"

Entry points are listed once, on the first lookup, and each is imported only when it is first
asked for (so a slow or broken third-party package costs nothing until used). A malformed or
broken entry point gives one `PluginWarning` naming it and is dropped; the rest of the registry
keeps working. Built-ins win over entry points of the same name (with a warning).
"""

from __future__ import annotations

import importlib
import importlib.metadata
import threading
import warnings
from collections.abc import Callable
from typing import Any

ENTRY_POINT_GROUP = "msq_hsi.plugins"
# appended only: an entry point names its kind
KINDS: tuple[str, ...] = ("scene_loader", "scorer", "sampler_hook", "planner", "exporter",
                         "generator")

class PluginError(LookupError, ValueError):
    """An unknown kind or name, a duplicate registration, or a plugin that failed to load."""


class PluginWarning(UserWarning):
    """A third-party entry point that is malformed or fails to load (it is skipped)."""


class Registry:
    """Named callables per kind, plus lazily loaded entry points of `group`."""

    def __init__(self, group: str = ENTRY_POINT_GROUP, kinds: tuple[str, ...] = KINDS) -> None:
        self.group = group
        self.kinds = kinds
        self._items: dict[str, dict[str, Callable[..., Any]]] = {k: {} for k in kinds}
        self._pending: dict[str, dict[str, Any]] = {k: {} for k in kinds}  # entry points
        self._broken: dict[str, dict[str, str]] = {k: {} for k in kinds}  # name -> reason
        self._discovered = False
        self._lock = threading.RLock()

    # -- registration -------------------------------------------------------------------------
    def register(self, kind: str, name: str, obj: Callable[..., Any] | None = None, *,
                 replace: bool = False) -> Any:
        """Register `obj` as plugin `name` of `kind`; without `obj`, a decorator that does.
        Registering a different object under a taken name needs `replace=True`."""
        self._check_kind(kind)
        if not name or "." in name:
            raise PluginError(f"plugin name {name!r} must be non-empty and have no '.'")

        def add(fn: Callable[..., Any]) -> Callable[..., Any]:
            if not callable(fn):
                raise PluginError(f"{kind} plugin {name!r} must be callable, got {type(fn)}")
            with self._lock:
                old = self._items[kind].get(name)
                if old is not None and old is not fn and not replace:
                    raise PluginError(f"{kind} plugin {name!r} is already registered "
                                      f"({_describe(old)}); pass replace=True to override")
                self._items[kind][name] = fn
            return fn

        return add if obj is None else add(obj)

    # -- lookup -------------------------------------------------------------------------------
    def available(self, kind: str) -> list[str]:
        """Sorted names of `kind`: built-ins and not-yet-loaded entry points (broken ones are
        left out once they have failed)."""
        self._check_kind(kind)
        self._prepare(kind)
        with self._lock:
            return sorted(set(self._items[kind]) | set(self._pending[kind]))

    def get(self, kind: str, name: str) -> Callable[..., Any]:
        """The callable registered as `name` of `kind` (an entry point is imported on first
        use). Raises `PluginError` listing what is available when there is none."""
        self._check_kind(kind)
        self._prepare(kind)
        with self._lock:
            if name in self._items[kind]:
                return self._items[kind][name]
            ep = self._pending[kind].pop(name, None)
            if ep is not None:
                fn = self._load(kind, name, ep)
                if fn is not None:
                    self._items[kind][name] = fn
                    return fn
            why = self._broken[kind].get(name)
        if why is not None:
            raise PluginError(f"{kind} plugin {name!r} failed to load: {why}")
        raise PluginError(f"unknown {kind} plugin {name!r}; available: "
                          f"{', '.join(self.available(kind)) or '(none)'}")

    def load_all(self, kind: str) -> dict[str, Callable[..., Any]]:
        """Every plugin of `kind` by name, entry points imported now; one that fails to load
        is warned about once and left out (the rest work)."""
        out = {}
        for name in self.available(kind):
            try:
                out[name] = self.get(kind, name)
            except PluginError:
                continue  # already warned by _load
        return out

    # -- internals ----------------------------------------------------------------------------
    def _check_kind(self, kind: str) -> None:
        if kind not in self.kinds:
            raise PluginError(f"unknown plugin kind {kind!r}; kinds: {', '.join(self.kinds)}")

    def _prepare(self, kind: str) -> None:
        self._discover()

    def _discover(self) -> None:
        """List the group's entry points once (nothing is imported here)."""
        with self._lock:
            if self._discovered:
                return
            self._discovered = True
            try:
                eps = importlib.metadata.entry_points(group=self.group)
            except Exception as exc:  # a corrupt installed distribution must not break lookups
                warnings.warn(f"could not list entry points of {self.group!r}: {exc}",
                              PluginWarning, stacklevel=4)
                return
            for ep in eps:
                label = f"entry point {ep.name!r} ({getattr(ep, 'value', '?')})"
                kind, dot, name = ep.name.partition(".")
                if not dot or not name or "." in name:
                    warnings.warn(f"{label} in {self.group!r} skipped: its name must be "
                                  f"'<kind>.<name>'", PluginWarning, stacklevel=4)
                elif kind not in self.kinds:
                    warnings.warn(f"{label} in {self.group!r} skipped: unknown kind {kind!r} "
                                  f"(kinds: {', '.join(self.kinds)})", PluginWarning, stacklevel=4)
                elif name in self._pending[kind]:
                    warnings.warn(f"{label} skipped: {kind} {name!r} is declared twice",
                                  PluginWarning, stacklevel=4)
                else:
                    self._pending[kind][name] = ep
            for kind in self.kinds:  # built-ins registered so far take precedence
                for name in set(self._pending[kind]) & set(self._items[kind]):
                    ep = self._pending[kind].pop(name)
                    warnings.warn(f"entry point {ep.name!r} ignored: {kind} {name!r} is a "
                                  f"built-in", PluginWarning, stacklevel=4)

    def _load(self, kind: str, name: str, ep: Any) -> Callable[..., Any] | None:
        try:
            fn = ep.load()
        except Exception as exc:  # any import-time failure of a third-party package
            why = f"{type(exc).__name__}: {exc}"
        else:
            if callable(fn):
                return fn
            why = f"it loads a {type(fn).__name__}, not a callable"
        self._broken[kind][name] = why
        warnings.warn(f"entry point {ep.name!r} ({getattr(ep, 'value', '?')}) of "
                      f"{self.group!r} skipped: {why}", PluginWarning, stacklevel=4)
        return None


def _describe(obj: Any) -> str:
    return f"{getattr(obj, '__module__', '?')}.{getattr(obj, '__qualname__', repr(obj))}"


REGISTRY = Registry()


def register(kind: str, name: str, obj: Callable[..., Any] | None = None, *,
             replace: bool = False) -> Any:
    """`@register("scorer", "humanise")` decorator (or `register(kind, name, fn)`) on the
    default registry."""
    return REGISTRY.register(kind, name, obj, replace=replace)
