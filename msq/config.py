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

import sys
import types
import typing
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields, is_dataclass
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


def compose(config_name: str, overrides: Sequence[str], schema: type[T]) -> T:
    """Compose `configs/<config_name>.yaml` with `key=value` overrides and check it against the
    dataclass `schema`; returns an instance of the schema. String keys are verbatim (module
    docstring)."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from hydra.errors import HydraException

    bad = [o for o in overrides if "=" not in o]
    if bad:
        raise ConfigError(f"expected key=value overrides, got {bad}")
    raw: dict[str, Any] = {}
    grammar = []
    try:
        for o in overrides:
            key, _, value = o.partition("=")
            path = key.lstrip("+").split(".")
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
        with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
            cfg = hydra_compose(config_name=config_name, overrides=grammar)
        OmegaConf.set_struct(cfg, False)  # the schema, not hydra's struct flag, decides the keys
        merged = OmegaConf.merge(OmegaConf.structured(schema), cfg, raw)
    except (HydraException, ValueError, KeyError) as err:
        raise ConfigError(f"{config_name}: {err}") from None
    return OmegaConf.to_object(merged)  # type: ignore[return-value]


def _value(key: str, text: str) -> Any:
    """`text` read with hydra's override value grammar (numbers, bools, lists, dicts, null)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException

    try:
        return OverridesParser.create().parse_override(f"{key}={text}").value()
    except HydraException as err:
        raise ConfigError(f"{key}={text}: not a value ({err})") from None


@dataclass
class Command:
    """One CLI verb: `run(overrides)` gets the `key=value` arguments."""

    help: str
    run: Callable[[list[str]], Any]


def main_for(prog: str, commands: dict[str, Command], argv: Sequence[str] | None = None) -> int:
    """Dispatch `prog VERB key=value ...`; prints usage for -h or an unknown verb."""
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in {"-h", "--help", "help"}:
        print(f"usage: {prog} VERB [key=value ...]\n\nverbs:")
        for name, cmd in commands.items():
            print(f"  {name:<20} {cmd.help}")
        return 0 if args else 2
    verb, rest = args[0], args[1:]
    if verb not in commands:
        print(f"{prog}: unknown verb {verb!r}; one of: {', '.join(commands)}", file=sys.stderr)
        return 2
    try:
        commands[verb].run(rest)
    except (ConfigError, ValueError, OSError) as err:
        # bad input, a file that is missing or cannot be written: one line, no traceback
        print(f"{prog} {verb}: error: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"{prog} {verb}: interrupted (nothing half-written is left; long jobs resume "
              "with the same command)", file=sys.stderr)
        return 130
    return 0
