"""The command-line verbs: `main_for` dispatches `prog VERB key=value ...` (one-line errors, exit
codes), `main_module` does the same for a `python -m` module, and `prog VERB --help` prints every
key of the verb's typed config with its type, its default and one line of doc (the YAML comment
or the dataclass field's trailing comment), from `Keys` sections a `Command` declares.
"""

from __future__ import annotations

import difflib
import inspect
import re
import sys
import typing
from collections.abc import Callable, Sequence
from dataclasses import MISSING, dataclass, fields, is_dataclass
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from msq.config import ConfigError, _merged, type_name
from msq_hsi.paths import config_dir


@dataclass(frozen=True)
class Keys:
    """One section of a verb's `--help`: the keys of the dataclass `schema` (nested dataclasses as
    dotted keys) with their types, the defaults and docs of configs/<config>.yaml (None: the
    dataclass's defaults and trailing comments alone). `root`: the field of `schema` that holds
    the keys (a wrapper such as `hsi synth`'s), left out of the key names."""

    schema: type
    config: str | None = None
    root: str = ""
    title: str = ""


@dataclass(frozen=True)
class KeyRow:
    key: str
    type: str
    default: str
    doc: str


_KEY_LINE = re.compile(r"^(\s*)([A-Za-z_][\w-]*)\s*:(.*)$")


def _split_comment(text: str) -> tuple[str, str | None]:
    """`value  # comment` -> (value, comment or None); a `#` inside quotes is part of the value."""
    quote = None
    for i, ch in enumerate(text):
        if quote:
            quote = None if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch == "#" and (i == 0 or text[i - 1].isspace()):
            return text[:i].rstrip(), text[i + 1:].strip()
    return text.rstrip(), None


def yaml_docs(config: str, prefix: str = "") -> dict[str, str]:
    """Dotted key -> its inline comment in configs/<config>.yaml and in the files its `defaults`
    list pulls in (a comment continued on the next lines, aligned under it, is joined)."""
    path = config_dir() / f"{config}.yaml"
    if not path.is_file():
        return {}
    docs: dict[str, str] = {}
    stack: list[tuple[int, str]] = []
    last: tuple[str, int] | None = None   # key and column of the comment being continued
    in_defaults = False
    above: list[str] = []   # comment lines right above a key (after the first key)
    seen_key = False
    for line in path.read_text().splitlines():
        stripped = line.strip()
        if not stripped:
            last, above = None, []
            continue
        if stripped.startswith("#"):
            if last and abs(line.index("#") - last[1]) <= 2:
                docs[last[0]] += " " + stripped.lstrip("#").strip()
            elif seen_key:
                last = None
                above.append(stripped.lstrip("#").strip())
            continue
        if stripped.startswith("- "):
            if in_defaults:
                item = stripped[2:].strip()
                if item == "_self_":
                    continue
                group, _, option = item.partition(":")
                group, _, package = group.strip().partition("@")
                if not option:  # "- default": a file beside this one, at the same package
                    docs = {**yaml_docs(str(Path(config).parent / group), prefix), **docs}
                    continue
                base = group.lstrip("/") if group.startswith("/") else str(
                    Path(config).parent / group)
                package = package or group.lstrip("/").replace("/", ".")
                docs = {**yaml_docs(f"{base}/{option.strip()}", f"{prefix}{package}."), **docs}
            continue
        match = _KEY_LINE.match(line)
        if not match:
            continue
        indent, key, rest = len(match.group(1)), match.group(2), match.group(3)
        while stack and stack[-1][0] >= indent:
            stack.pop()
        dotted = prefix + ".".join([k for _, k in stack] + [key])
        stack.append((indent, key))
        in_defaults = not indent and key == "defaults"
        _, comment = _split_comment(rest)
        last, seen_key = None, True
        if comment:
            docs[dotted] = comment
            last = (dotted, line.index("#", len(line) - len(rest)))
        elif above:
            docs[dotted] = " ".join(above)
        above = []
    return docs


def source_docs(cls: type) -> dict[str, str]:
    """Field name -> the trailing comment of its line in the class source (base classes too)."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if not is_dataclass(klass):
            continue
        try:
            source = inspect.getsource(klass)
        except (OSError, TypeError):
            continue
        above: list[str] = []
        for line in source.splitlines():
            if line.strip().startswith("#"):
                above.append(line.strip().lstrip("#").strip())
                continue
            match = re.match(r"^\s+(\w+)\s*:", line)
            comment = _split_comment(line)[1]
            if match and (comment or above):
                docs[match.group(1)] = comment or " ".join(above)
            above = []
    return docs


def show_value(value: Any) -> str:
    """A default as one would type it after `key=` (null, true, [a, b], {k: v})."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(show_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {show_value(v)}" for k, v in value.items()) + "}"
    if value == "":
        return '""'
    return str(value)


def key_rows(spec: Keys) -> list[KeyRow]:
    """Every key of `spec` with its type, default ("(required)" for `???`) and doc."""
    merged = (_merged(spec.config, [], spec.schema) if spec.config
              else OmegaConf.structured(spec.schema))
    values = OmegaConf.to_container(merged, resolve=False)
    schema: Any = spec.schema
    if spec.root:
        schema = typing.get_type_hints(schema)[spec.root]
        values = values[spec.root]  # type: ignore[index]
    docs = yaml_docs(spec.config) if spec.config else {}
    rows: list[KeyRow] = []

    def walk(cls: type, node: Any, prefix: str) -> None:
        hints = typing.get_type_hints(cls)
        own = source_docs(cls)
        for f in fields(cls):
            if f.name.startswith("_"):
                continue
            key, hint = prefix + f.name, hints[f.name]
            value = node.get(f.name, MISSING) if isinstance(node, dict) else MISSING
            if isinstance(hint, type) and is_dataclass(hint):
                walk(hint, value, key + ".")
                continue
            shown = "(required)" if value == "???" else "" if value is MISSING else \
                show_value(value)
            rows.append(KeyRow(key, type_name(hint), shown, docs.get(key) or own.get(f.name, "")))

    walk(schema, values, "")
    return rows


def verb_help(prog: str, verb: str, cmd: Command) -> str:
    """The text of `prog VERB --help`."""
    lines = [f"usage: {' '.join(p for p in (prog, verb) if p)} [key=value ...]", "", cmd.help]
    specs = cmd.keys() if cmd.keys is not None else ()
    for spec in [specs] if isinstance(specs, Keys) else specs:
        rows = key_rows(spec)
        source = f", default from configs/{spec.config}.yaml" if spec.config else ", default"
        lines += ["", f"{spec.title or 'keys'} (type{source}):"]
        kw = max([len(r.key) for r in rows] + [3])
        tw = min(max([len(r.type) for r in rows] + [4]), 20)
        dw = min(max([len(r.default) for r in rows] + [7]), 20)
        for r in rows:
            lines.append(f"  {r.key:<{kw}}  {r.type:<{tw}}  {r.default:<{dw}}  {r.doc}".rstrip())
    lines += ["", "str keys take their value verbatim (paths with spaces, sentences, demo:NAME);",
              "the others use hydra's value grammar: true, 3, 1e-3, [a, b], {k: v}, null.",
              "A nested key is group.key=value."]
    return "\n".join(lines)


@dataclass
class Command:
    """One CLI verb: `run(overrides)` gets the `key=value` arguments; `keys()` (called only for
    `--help`, so a verb's schema module is imported only then) gives the sections of its keys."""

    help: str
    run: Callable[[list[str]], Any]
    keys: Callable[[], Keys | Sequence[Keys]] | None = None


HELP_FLAGS = ("-h", "--help")


def main_for(prog: str, commands: dict[str, Command], argv: Sequence[str] | None = None) -> int:
    """Dispatch `prog VERB key=value ...`; prints usage for -h or an unknown verb, and a verb's
    keys for `prog VERB --help` (or `prog help VERB`)."""
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) >= 2 and args[0] == "help" and args[1] in commands:
        args = [args[1], "--help"]
    if not args or args[0] in {*HELP_FLAGS, "help"}:
        print(f"usage: {prog} VERB [key=value ...]   ({prog} VERB --help: the verb's keys)"
              "\n\nverbs:")
        for name, cmd in commands.items():
            print(f"  {name:<20} {cmd.help}")
        return 0 if args else 2
    verb, rest = args[0], args[1:]
    if verb not in commands:
        close = difflib.get_close_matches(verb, list(commands), n=1)
        print(f"{prog}: unknown verb {verb!r}{f' (did you mean {close[0]}?)' if close else ''}; "
              f"one of: {', '.join(commands)}", file=sys.stderr)
        return 2
    if any(a in HELP_FLAGS for a in rest):
        return _guarded(f"{prog} {verb}",
                        lambda: print(verb_help(prog, verb, commands[verb]), flush=True))
    return _guarded(f"{prog} {verb}", lambda: commands[verb].run(rest))


def main_module(prog: str, run: Callable[[list[str]], Any],
                argv: Sequence[str] | None = None, keys: Keys | None = None,
                about: str = "") -> int:
    """`python -m MODULE key=value ...` for a module whose `main(argv)` composes its own config
    (affordance.train, affordance.evaluate, hsi.synth.crops, hsi.stage2.train): the same
    one-line errors and exit codes as a verb of `main_for`, instead of a traceback for a
    mistyped key or a missing folder, and `--help` listing `keys` under the line `about`.
    `prog` names the command in the message (e.g. "python -m affordance.train")."""
    args = list(sys.argv[1:] if argv is None else argv)
    if keys is not None and any(a in HELP_FLAGS for a in args):
        return _guarded(prog, lambda: print(verb_help(prog, "", Command(about, run,
                                                                       lambda: keys)),
                                            flush=True))
    return _guarded(prog, lambda: run(args))


def _guarded(label: str, work: Callable[[], Any]) -> int:
    """Run `work`; bad input (ConfigError, ValueError, OSError) is one line `LABEL: error: ...`
    and exit code 1, never a traceback; Ctrl-C is 130, a closed pipe 141."""
    try:
        work()
    except BrokenPipeError:  # `prog VERB --help | head`: the reader has all it wanted
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except (ConfigError, ValueError, OSError) as err:
        # bad input, a file that is missing or cannot be written: one line, no traceback
        text = " ".join(str(err).split("\n"))
        print(f"{label}: error: {text}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"{label}: interrupted (nothing half-written is left; long jobs resume "
              "with the same command)", file=sys.stderr)
        return 130
    return 0
