"""Hydra configs for the command-line tools: YAML files under `configs/`, typed by dataclasses.

The tools use hydra's compose API rather than `@hydra.main`, so they neither change the working
directory nor take over logging, and the same config can be built from Python or a test.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

from omegaconf import OmegaConf

from msq_hsi.paths import config_dir

T = TypeVar("T")


class ConfigError(ValueError):
    """A config override or value that does not fit the tool's schema."""


def compose(config_name: str, overrides: Sequence[str], schema: type[T]) -> T:
    """Compose `configs/<config_name>.yaml` with `key=value` overrides and check it against the
    dataclass `schema`; returns an instance of the schema."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from hydra.errors import HydraException

    bad = [o for o in overrides if "=" not in o]
    if bad:
        raise ConfigError(f"expected key=value overrides, got {bad}")
    try:
        with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
            cfg = hydra_compose(config_name=config_name, overrides=list(overrides))
        merged = OmegaConf.merge(OmegaConf.structured(schema), cfg)
    except (HydraException, ValueError, KeyError) as err:
        raise ConfigError(f"{config_name}: {err}") from None
    return OmegaConf.to_object(merged)  # type: ignore[return-value]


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
    except (ConfigError, FileNotFoundError, ValueError) as err:
        print(f"{prog} {verb}: error: {err}", file=sys.stderr)
        return 1
    return 0
