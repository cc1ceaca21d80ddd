"""`msq evaluate-prompts`: does the text-to-motion bundle do what everyday sentences ask?

    msq evaluate-prompts checkpoint=checkpoints/msq-t2m out=outputs/eval/prompts

Each prompt of the suite (configs/prompts/everyday.yaml: categories of paraphrases, each with
physical checks such as "forward_m >= 1.0") is generated `samples` times (seeds seed,
seed + 1, ...) at the length the bundle's estimator gives, as a user would get it; each sample
is measured (`msq.eval.prompt_measures`) and each check passes or fails on it. The table gives,
per category and overall, the share of (sample, check) pairs that pass and the share of samples
passing all their checks; OUT.json has every measured fact. The suite is the figure that says
whether the model follows text, beyond the captions its evaluator knows.
"""

from __future__ import annotations

import json
import operator
import re
import shlex
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from msq.eval.prompt_measures import MEASURES, measure
from msq_hsi.paths import config_file

OPS = {">=": operator.ge, "<=": operator.le, ">": operator.gt, "<": operator.lt}
_CHECK = re.compile(r"^\s*([a-z_]+)\s*(>=|<=|>|<)\s*(-?\d+(?:\.\d+)?)\s*$")


@dataclass
class PromptsEvalConfig:
    checkpoint: str = "checkpoints/msq-t2m"      # t2m generator bundle
    suite: str = "everyday"          # a YAML file, or a name under configs/prompts/
    samples: int = 3                 # generations per prompt (seeds seed, seed + 1, ...)
    seed: int = 0                    # first seed of the samples
    steps: int = 5                   # K sampling iterations
    cfg: float = 4.0                 # classifier-free guidance scale
    temperature: float = 1.0         # sampling temperature (0 = greedy)
    precision: str = "fp32"           # fp32 | bf16
    length: int | None = None        # frames; None = the bundle's length estimator
    out: str = "outputs/eval/prompts"  # writes OUT.md and OUT.json
    threads: int = 1                 # torch threads; 0 = torch's default


@dataclass(frozen=True)
class Check:
    fact: str
    op: str
    value: float

    @classmethod
    def parse(cls, text: str, where: str) -> Check:
        m = _CHECK.match(str(text))
        if not m:
            raise ValueError(f"{where}: check {text!r}: expected 'fact op number' with op one "
                             f"of {list(OPS)}, e.g. 'forward_m >= 1.0'")
        if m.group(1) not in MEASURES:
            raise ValueError(f"{where}: check {text!r}: unknown fact {m.group(1)!r}; facts: "
                             f"{', '.join(MEASURES)}")
        return cls(m.group(1), m.group(2), float(m.group(3)))

    def passes(self, facts: dict[str, float]) -> bool:
        return bool(OPS[self.op](facts[self.fact], self.value))

    def __str__(self) -> str:
        return f"{self.fact} {self.op} {self.value:g}"


def load_suite(path: str | Path) -> dict[str, dict[str, Any]]:
    """The suite YAML -> {category: {"checks": [Check], "prompts": [str]}}, every entry
    checked (an empty prompt, an unknown fact, a category without checks are errors)."""
    import yaml

    name = str(path)[:-5] if str(path).endswith(".yaml") else str(path)
    p = Path(path) if Path(path).is_file() else config_file("prompts", f"{name}.yaml")
    if not p.is_file():
        raise FileNotFoundError(f"suite={path}: not found; expected a YAML file of categories "
                                "or a suite name under configs/prompts/ (e.g. everyday)")
    try:
        data = yaml.safe_load(p.read_text())
    except yaml.YAMLError as err:
        raise ValueError(f"suite={path}: not valid YAML: {' '.join(str(err).split())}") from None
    cats = data.get("categories") if isinstance(data, dict) else None
    if not isinstance(cats, dict) or not cats:
        raise ValueError(f"suite={path}: expected a top-level 'categories:' mapping")
    out = {}
    for name, body in cats.items():
        where = f"suite={path}, category {name!r}"
        if not isinstance(body, dict) or not body.get("checks") or not body.get("prompts"):
            raise ValueError(f"{where}: expected 'checks:' and 'prompts:' lists, both non-empty")
        for key in ("checks", "prompts"):
            if not isinstance(body[key], list) or not all(isinstance(x, str) for x in body[key]):
                raise ValueError(f"{where}: {key} must be a list of strings, got "
                                 f"{body[key]!r}")
        prompts = list(body["prompts"])
        for i, t in enumerate(prompts):
            if not t.strip():
                raise ValueError(f"{where}: prompt {i} is empty")
        out[str(name)] = {"checks": [Check.parse(c, where) for c in body["checks"]],
                          "prompts": prompts}
    return out


def score_category(checks: list[Check], facts: list[list[dict[str, float]]]
                   ) -> dict[str, Any]:
    """Facts per prompt per sample -> pass counts: `checks` (sample, check) pairs passed of
    all, `samples` samples passing every check, and per check its pass count."""
    per_check = [sum(c.passes(f) for samples in facts for f in samples) for c in checks]
    n_samples = sum(len(s) for s in facts)
    whole = sum(all(c.passes(f) for c in checks) for samples in facts for f in samples)
    return {"checks_passed": int(sum(per_check)), "checks_total": n_samples * len(checks),
            "samples_passed": int(whole), "samples_total": n_samples,
            "per_check": {str(c): int(k) for c, k in zip(checks, per_check, strict=True)}}


def check_config(cfg: PromptsEvalConfig) -> dict[str, dict[str, Any]]:
    """Everything a run can get wrong before the model loads; returns the loaded suite."""
    from msq.task_configs import check_length
    from msq_hsi.atomic import check_output

    suite = load_suite(cfg.suite)
    if cfg.samples < 1:
        raise ValueError(f"samples={cfg.samples}: expected at least 1 generation per prompt")
    if cfg.threads < 0:
        raise ValueError(f"threads={cfg.threads}: expected >= 0 (0 = torch's default)")
    check_length(cfg.length, cfg.checkpoint)
    check_output(f"{cfg.out}.json", "out")
    check_output(f"{cfg.out}.md", "out")
    return suite


def run(cfg: PromptsEvalConfig, command: str | None = None) -> dict[str, Any]:
    import torch

    from msq.eval.tasks_report import machine_info
    from msq.tasks.generate import generate
    from msq.transformer_io import load_generator
    from msq_hsi.atomic import write_atomic

    suite = check_config(cfg)
    if cfg.threads > 0:
        torch.set_num_threads(cfg.threads)
    gen = load_generator(cfg.checkpoint)
    start = time.perf_counter()
    categories: dict[str, Any] = {}
    for name, body in suite.items():
        prompts = body["prompts"]
        facts: list[list[dict[str, float]]] = [[] for _ in prompts]
        for s in range(cfg.samples):
            motions = generate(gen, prompts, cfg.length, steps=cfg.steps, cfg_scale=cfg.cfg,
                               temperature=cfg.temperature, seed=cfg.seed + s,
                               precision=cfg.precision)
            for i, m in enumerate(motions):
                facts[i].append(measure(m.joints, m.fps))
        categories[name] = score_category(body["checks"], facts) | {
            "checks": [str(c) for c in body["checks"]],
            "prompts": [{"text": t, "facts": f,
                         "passed": [[c.passes(x) for c in body["checks"]] for x in f]}
                        for t, f in zip(prompts, facts, strict=True)]}
    total = {k: sum(c[k] for c in categories.values()) for k in
             ("checks_passed", "checks_total", "samples_passed", "samples_total")}
    args = sys.argv[1:]
    args = args[1:] if args[:1] == ["evaluate-prompts"] else args
    payload = {"command": command or "msq evaluate-prompts " + shlex.join(args),
               "config": asdict(cfg), "machine": machine_info(), "overall": total,
               "categories": categories, "wall_s": round(time.perf_counter() - start, 2)}
    write_atomic(f"{cfg.out}.json", json.dumps(payload, indent=1))
    write_atomic(f"{cfg.out}.md", render_markdown(payload))
    return payload


def _pct(a: int, b: int) -> str:
    return f"{100.0 * a / b:.1f} %" if b else "—"


def render_markdown(payload: dict[str, Any]) -> str:
    cfg, mach, tot = payload["config"], payload["machine"], payload["overall"]
    lines = ["# Everyday prompt suite", "", f"Command: `{payload['command']}`", "",
             f"Machine: {mach['cpu']}, {mach['cores']} cores, torch {mach['torch']}; "
             f"{payload['wall_s']:.0f} s.", "",
             f"Bundle `{cfg['checkpoint']}`, suite `{cfg['suite']}`: {cfg['samples']} samples "
             f"per prompt (seeds {cfg['seed']}..), K={cfg['steps']}, cfg {cfg['cfg']}, length "
             + ("from the estimator" if cfg["length"] is None else f"{cfg['length']} frames")
             + ". Checks: facts of msq.eval.prompt_measures.", "",
             "| Category | Prompts | Checks passed | Samples passing all | Weakest check |",
             "|---|---|---|---|---|"]
    for name, c in payload["categories"].items():
        worst = min(c["per_check"].items(), key=lambda kv: kv[1])
        lines.append(f"| {name} | {len(c['prompts'])} | "
                     f"{_pct(c['checks_passed'], c['checks_total'])} | "
                     f"{_pct(c['samples_passed'], c['samples_total'])} | "
                     f"{worst[0]} ({worst[1]}/{c['samples_total']}) |")
    lines += [f"| **overall** | {sum(len(c['prompts']) for c in payload['categories'].values())}"
              f" | {_pct(tot['checks_passed'], tot['checks_total'])} | "
              f"{_pct(tot['samples_passed'], tot['samples_total'])} | |", "",
              "## Per prompt (mean over samples of each checked fact; ✓ = passed in every "
              "sample)", ""]
    for name, c in payload["categories"].items():
        lines += [f"### {name}", "", "| Prompt | " + " | ".join(c["checks"]) + " |",
                  "|---|" + "---|" * len(c["checks"])]
        for p in c["prompts"]:
            cells = []
            for k, check in enumerate(c["checks"]):
                fact = check.split()[0]
                mean = float(np.mean([f[fact] for f in p["facts"]]))
                ok = sum(s[k] for s in p["passed"])
                cells.append(f"{mean:.2f} ({ok}/{len(p['passed'])}"
                             f"{' ✓' if ok == len(p['passed']) else ''})")
            lines.append(f"| {p['text']} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines).rstrip() + "\n"


def prompts_config(overrides: list[str]) -> PromptsEvalConfig:
    from msq.config import compose

    return compose("eval/prompts", overrides, PromptsEvalConfig)


def main(overrides: list[str] | None = None) -> None:
    cfg = prompts_config(list(overrides or []))
    payload = run(cfg)  # run checks everything before the model loads (check_config)
    tot = payload["overall"]
    print(f"prompt suite: {_pct(tot['checks_passed'], tot['checks_total'])} of checks pass, "
          f"{_pct(tot['samples_passed'], tot['samples_total'])} of samples pass all -> "
          f"{cfg.out}.md")
