"""msq.config: composing a verb's config (unknown keys, wrong types, required keys named) and
`VERB --help` of both command lines, built from each verb's schema and YAML file."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import dataclass, field

import pytest

from hsi.cli import COMMANDS as HSI_COMMANDS
from hsi.cli import main as hsi_main
from msq.cli import COMMANDS as MSQ_COMMANDS
from msq.cli import main as msq_main
from msq.config import ConfigError, compose
from msq.verbs import Keys, key_rows, yaml_docs
from msq_hsi.paths import CHECKOUT

VERBS = [("msq", v) for v in MSQ_COMMANDS] + [("hsi", v) for v in HSI_COMMANDS]
ALL_MSQ = {"convert", "info", "compose", "generate", "control", "inpaint", "edit",
           "train-tokenizer", "train-transformer", "evaluate-tasks", "train-evaluator",
           "reconstruct"}
ALL_HSI = {"generate", "demo", "score", "render", "synth"}


def _sections(prog: str, verb: str) -> list[Keys]:
    cmd = (MSQ_COMMANDS if prog == "msq" else HSI_COMMANDS)[verb]
    assert cmd.keys is not None, f"{prog} {verb} has no --help keys"
    specs = cmd.keys()
    return [specs] if isinstance(specs, Keys) else list(specs)


def test_every_verb_is_listed() -> None:
    """The verbs the help test must cover (a new verb joins VERBS by itself)."""
    assert set(MSQ_COMMANDS) >= ALL_MSQ and set(HSI_COMMANDS) >= ALL_HSI


@pytest.mark.parametrize("prog, verb", VERBS)
def test_help_lists_every_key_with_type_default_and_doc(prog, verb, capsys) -> None:
    main = msq_main if prog == "msq" else hsi_main
    assert main([verb, "--help"]) == 0
    text = capsys.readouterr().out
    assert text.startswith(f"usage: {prog} {verb} [key=value ...]")
    assert "expected key=value" not in text
    rows = [r for spec in _sections(prog, verb) for r in key_rows(spec)]
    assert len(rows) >= 3
    lines = [ln for ln in text.splitlines() if ln.startswith("  ")]  # the key rows
    pos = 0
    for r in rows:
        assert r.doc, f"{prog} {verb}: key {r.key} has no doc (YAML comment or source comment)"
        assert r.type and r.default, (prog, verb, r)
        # one line per key, sections in order (a key such as out= can be in several): the key,
        # its type, its default, its doc, in that order
        found = next((i for i in range(pos, len(lines))
                      if lines[i].split() and lines[i].split()[0] == r.key), None)
        assert found is not None, f"{prog} {verb} --help does not list {r.key}"
        line, pos = lines[found], found + 1
        at = [line.index(part, len(r.key) + 2) for part in (r.type, r.default)]
        assert at == sorted(at) and line.rstrip().endswith(r.doc), line
    # -h is the same
    assert main([verb, "-h"]) == 0 and capsys.readouterr().out == text


def test_hsi_generate_help_shows_text_num_hooks_with_defaults(capsys) -> None:
    assert hsi_main(["generate", "--help"]) == 0
    lines = {ln.split()[0]: ln.split() for ln in capsys.readouterr().out.splitlines()
             if ln.startswith("  ")}
    assert lines["text"][:5] == ["text", "str", "sit", "on", "the"]
    assert lines["num"][:3] == ["num", "int", "1"]
    assert lines["hooks"][:3] == ["hooks", "list[str]", "[]"]
    assert lines["start"][:5] == ["start", "list[float]", "|", "None", "null"]
    assert lines["hook_options"][1].startswith("dict[str,")


def test_msq_help_shows_required_keys_and_nested_groups(capsys) -> None:
    assert msq_main(["generate", "-h"]) == 0
    out = capsys.readouterr().out
    assert any(ln.split()[:3] == ["text", "str", "(required)"] for ln in out.splitlines())
    assert msq_main(["help", "train-tokenizer"]) == 0  # `prog help VERB` too
    out = capsys.readouterr().out
    assert any(ln.split()[:3] == ["tokenizer.width", "int", "64"] for ln in out.splitlines())
    assert hsi_main(["render", "--help"]) == 0
    out = capsys.readouterr().out
    assert "command keys" in out and "render options (also as render.KEY)" in out
    assert any(ln.split()[:2] == ["colours.body", "list[float]"] for ln in out.splitlines())


def test_help_of_generation_verbs_does_not_import_torch() -> None:
    code = ("import sys; from msq.cli import main as m; from hsi.cli import main as h; "
            "m(['generate', '--help']); m(['convert', '--help']); h(['generate', '--help']); "
            "h(['score', '--help']); print('torch' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], cwd=CHECKOUT, capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "False"


def test_yaml_docs_follow_nesting_continuations_and_defaults_lists() -> None:
    docs = yaml_docs("train/tokenizer")
    assert docs["tokenizer.width"].startswith("conv channels")   # from configs/tokenizer/
    assert docs["batch_size"] == "per process"
    score = yaml_docs("score")
    assert score["contact_threshold"].endswith("null: the scorer's default (proxy 0.05, "
                                               "humanise 0)")     # continued on the next line
    assert yaml_docs("eval/evaluator")["model.embed_dim"].startswith("joint embedding space")
    assert yaml_docs("synth/small")["n_scenes"].startswith("rooms")  # via "- default"


@dataclass
class _Inner:
    size: int = 2                # the size


@dataclass
class _Schema:
    path: str = "???"            # a path
    count: int = 1               # how many
    opts: dict = field(default_factory=dict)  # free-form
    inner: _Inner = field(default_factory=_Inner)


@pytest.mark.parametrize("args, message", [
    (["path=a", "cuont=2"], "unknown key cuont=; did you mean count=?"),
    (["path=a", "inner.sise=2"], "unknown key inner.sise=; did you mean inner.size=?"),
    (["path=a", "count=many"], "count=many: expected a value of type int"),
    (["path=a", "path.x=1"], "path.x=: path is a str key, not a group with keys of its own"),
    (["count=2"], "verb: missing path="),
    (["path"], "expected key=value arguments, got ['path']"),
])
def test_compose_errors_name_the_key(args, message) -> None:
    with pytest.raises(ConfigError) as err:
        compose(None, args, _Schema, name="verb")
    assert message in str(err.value) and "\n" not in str(err.value)


def test_compose_without_yaml_takes_strings_verbatim() -> None:
    cfg = compose(None, ["path=/my data (v2)/x: y.npz", "opts={a: 1}", "inner.size=5"], _Schema)
    assert cfg.path == "/my data (v2)/x: y.npz" and cfg.opts == {"a": 1} and cfg.inner.size == 5


@pytest.mark.parametrize("module, key", [("affordance.train", "rewrite_share"),
                                         ("affordance.evaluate", "checkpoint"),
                                         ("hsi.synth.crops", "train_crops"),
                                         ("hsi.stage2.train", "predicted_share")])
def test_python_m_modules_list_their_keys(module, key) -> None:
    """`python -m MODULE --help` lists the module's keys (their usage line promises it)."""
    proc = subprocess.run([sys.executable, "-m", module, "--help"], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith(f"usage: python -m {module} [key=value ...]")
    line = next(x for x in proc.stdout.splitlines() if x.strip().startswith(key + " "))
    assert len(line.split()) >= 4        # key, type, default and its doc
