"""Hydra configs for the command-line tools: YAML files under `configs/`, typed by dataclasses.

The tools use hydra's compose API rather than `@hydra.main`, so they neither change the working
directory nor take over logging, and the same config can be built from Python or a test.

Keys of the schema (`key=...` or nested `group.key=...`) are set as values after hydra composed
the file: a `str` field (or `str | None`) verbatim, so paths with spaces, parentheses or colons,
sentences with commas and apostrophes, and names like "demo:living_room" work in every verb
(`null` still means None where None is allowed); any other field is read with hydra's value
grammar (`true`, `3`, `1e-3`, `[a, b]`, `{k: v}`, `null`) but is never taken for a config group
of the same name (`render=true` sets the field `render`, whatever configs/render/ holds), and a
field the YAML file leaves out can still be set. Deletions (`~key`), keys the schema lacks and
nested dataclasses (config groups) go through hydra as usual.
"""

from __future__ import annotations

import difflib
import re
import types
import typing
from collections.abc import Sequence
from dataclasses import fields, is_dataclass
from typing import Any, TypeVar

from omegaconf import OmegaConf

from msq_hsi.paths import config_dir

T = TypeVar("T")


class ConfigError(ValueError):
    """A config override or value that does not fit the tool's schema."""


def _field_kind(schema: type, path: Sequence[str]) -> str | None:
    """What the dotted field `path` of the dataclass `schema` holds: "str" (typed str), "str?"
    (str | None), "value" (anything else but a nested dataclass), None (not a field, or a
    nested dataclass: hydra composes those)."""
    hint: Any = schema
    for part in path:
        if not (isinstance(hint, type) and is_dataclass(hint)):
            return None
        names = {f.name for f in fields(hint)}
        if part not in names:
            return None
        hint = typing.get_type_hints(hint).get(part)
    args = set(typing.get_args(hint)) if isinstance(
        hint, types.UnionType | typing._UnionGenericAlias) else set()  # type: ignore[attr-defined]
    if hint is str:
        return "str"
    if args == {str, type(None)}:
        return "str?"
    if isinstance(hint, type) and is_dataclass(hint):
        return None
    return "value"


def _unknown_key(schema: type, key: str) -> str | None:
    """Why the dotted `key` is not a key of `schema` (None when it is one, or when it reaches
    into a free-form field such as a dict, which hydra checks)."""
    hint: Any = schema
    path = key.split(".")
    for depth, part in enumerate(path):
        if not (isinstance(hint, type) and is_dataclass(hint)):
            free = hint is Any or typing.get_origin(hint) is dict or hint is dict
            if free:
                return None
            parent = ".".join(path[:depth])
            return (f"{key}=: {parent} is a {type_name(hint)} key, not a group with keys of its "
                    f"own; set it as {parent}=VALUE")
        names = [f.name for f in fields(hint) if not f.name.startswith("_")]
        if part not in names:
            where = ".".join(path[:depth])
            close = difflib.get_close_matches(part, names, n=1)
            hint_text = f"; did you mean {'.'.join([*path[:depth], close[0]])}=?" if close else ""
            return (f"unknown key {key}={hint_text} ({where + ' has' if where else 'the keys are'}"
                    f" {', '.join(names)}; --help lists them)")
        hint = typing.get_type_hints(hint).get(part)
    return None


def _merged(config_name: str | None, overrides: Sequence[str], schema: type) -> Any:
    """The composed config as a DictConfig typed by `schema`, before it becomes an object."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from hydra.errors import HydraException

    bad = [o for o in overrides if "=" not in o and not o.startswith("~")]
    if bad:
        raise ConfigError(f"expected key=value arguments, got {bad} (--help lists the keys)")
    raw: dict[str, Any] = {}
    grammar = []
    where = config_name or schema.__name__
    try:
        for o in overrides:
            key, _, value = o.partition("=")
            path = key.lstrip("+").split(".")
            problem = _unknown_key(schema, key.lstrip("+~").split("@")[0])
            if problem:
                raise ConfigError(problem)
            kind = None if key.startswith("~") else _field_kind(schema, path)
            if kind is None:
                grammar.append(o)
                continue
            node = raw
            for part in path[:-1]:
                node = node.setdefault(part, {})
            if kind == "value":
                node[path[-1]] = _value(path[-1], value)
            else:
                node[path[-1]] = None if value == "null" and kind == "str?" else value
        if config_name is None:
            if grammar:
                raise ConfigError(f"cannot set {grammar} here: only the keys of {where}")
            cfg = OmegaConf.create({})
        else:
            with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
                cfg = hydra_compose(config_name=config_name, overrides=grammar)
        OmegaConf.set_struct(cfg, False)  # the schema, not hydra's struct flag, decides the keys
        return OmegaConf.merge(OmegaConf.structured(schema), cfg, raw)
    except ConfigError:
        raise
    except (HydraException, ValueError, KeyError) as err:
        wrong = _wrong_type(schema, overrides, getattr(err, "full_key", None))
        if wrong:
            raise ConfigError(wrong) from None
        text = " ".join(str(err).split())  # one line: hydra's messages span several
        raise ConfigError(f"{where}: {text}") from None


def _hint_at(schema: type, key: str) -> Any:
    """The type of the dotted field `key` of `schema` (None when there is none)."""
    hint: Any = schema
    for part in key.split("."):
        if not (isinstance(hint, type) and is_dataclass(hint)):
            return None
        hint = typing.get_type_hints(hint).get(part)
    return hint


def _wrong_type(schema: type, overrides: Sequence[str], full_key: str | None) -> str | None:
    """`key=VALUE: expected TYPE` for the override whose value did not fit its field."""
    if not full_key:
        return None
    key = re.sub(r"\[\d+\]", "", str(full_key))
    given = [o.partition("=")[2] for o in overrides if o.partition("=")[0].lstrip("+") == key]
    hint = _hint_at(schema, key)
    if not given or hint is None:
        return None
    return f"{key}={given[-1]}: expected a value of type {type_name(hint)}"


def compose(config_name: str | None, overrides: Sequence[str], schema: type[T],
            name: str | None = None) -> T:
    """Compose `configs/<config_name>.yaml` with `key=value` overrides and check it against the
    dataclass `schema`; returns an instance of the schema. String keys are verbatim (module
    docstring). `config_name` None: the schema's own defaults, no YAML file. A key the schema
    lacks and a required key left unset (`???`) are ConfigErrors naming them (and `name`, the
    verb, default the config's name)."""
    from omegaconf.errors import OmegaConfBaseException

    where = name or config_name or schema.__name__
    merged = _merged(config_name, overrides, schema)
    missing = sorted(OmegaConf.missing_keys(merged))
    if missing:
        see = f" (see configs/{config_name}.yaml)" if config_name else ""
        raise ConfigError(f"{where}: missing {', '.join(k + '=' for k in missing)}{see}")
    try:
        return OmegaConf.to_object(merged)  # type: ignore[return-value]
    except OmegaConfBaseException as err:
        raise ConfigError(f"{where}: {' '.join(str(err).split())}") from None


def _value(key: str, text: str) -> Any:
    """`text` read with hydra's override value grammar (numbers, bools, lists, dicts, null)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException

    try:
        return OverridesParser.create().parse_override(f"{key}={text}").value()
    except HydraException as err:
        raise ConfigError(f"{key}={text}: not a value ({err})") from None


# ---- --help: every key of a verb, from its schema and YAML file ---------------------------------


def type_name(hint: Any) -> str:
    """`str`, `int | None`, `list[float]`, ... as written in a schema."""
    if isinstance(hint, type) and not typing.get_args(hint):
        return hint.__name__
    return str(hint).replace("typing.", "").replace("NoneType", "None")
