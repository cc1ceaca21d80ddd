"""The `hsi evaluate` verbs (configs/hsi_evaluate.yaml):

    hsi evaluate data=DIR generator=control out=DIR [...]       run (or resume) and tabulate
    hsi evaluate merge inputs=[DIR,DIR,...] out=DIR             shards -> one table
    hsi evaluate compare a=DIR b=DIR [out=FILE.md]              two tables side by side

A run checks its settings, the dataset and the output folder before the first case; prints
progress; appends `cases.jsonl` case by case; then writes `table.json`, `table.md`, the plots
and `worst.png` (`hsi.evaluate.table`, `hsi.evaluate.plots`). Killed at any point, the same
command continues where it stopped and gives the same table.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hsi.evaluate.run import EvaluateConfig
from msq_hsi.atomic import check_output, writable_dir, write_atomic


@dataclass
class MergeConfig:
    inputs: list[str] = field(default_factory=list)
    out: str = "outputs/evaluate_merged"
    worst: int = 8


@dataclass
class CompareConfig:
    a: str = "???"
    b: str = "???"
    out: str | None = None


def _evaluator(settings: dict[str, Any]) -> Any:
    if not settings.get("retrieval"):
        return None
    from msq.eval.evaluator import Evaluator
    from msq_hsi.paths import checkpoint_path

    return Evaluator.from_pretrained(checkpoint_path(settings["evaluator"]))


def finish(out: Path, records: list[dict], settings: dict[str, Any], dataset: Any,
           worst: int, pictures: bool = True) -> dict[str, Any]:
    """The table, plots and worst-case sheet of `records` into `out` (`pictures=False`: the
    table alone, as a shard of several writes it: `merge` draws the pictures of the whole)."""
    from hsi.evaluate.plots import figure_plots, histogram, worst_sheet
    from hsi.evaluate.table import table, write_table

    tab = table(records, settings, out / "motions", _evaluator(settings))
    write_table(out, tab)
    if not pictures:
        return tab
    figure_plots(tab, out)
    histogram(records, out)
    if worst > 0 and dataset is not None:
        worst_sheet(records, settings["generator"], out, dataset, worst)
    return tab


def evaluate(cfg: EvaluateConfig) -> dict[str, Any]:
    from hsi.evaluate.cases import select
    from hsi.evaluate.execute import connect_ray, execute
    from hsi.evaluate.run import append, check_settings, dataset_of, read_records
    from hsi.pipeline import PipelineConfig
    from hsi.plugins import get
    from hsi.scene_condition import check_source

    get("generator", cfg.generator)
    for hook in cfg.hooks:
        get("sampler_hook", hook)
    pcfg = PipelineConfig(**{**cfg.pipeline, "text": "check"})   # its settings, before any case
    # affordance=oracle without a motion file: each case's ground truth (`case_records`)
    check_source(pcfg.affordance, pcfg.affordance_checkpoint,
                 pcfg.affordance_motion or "the case's ground truth")
    check_arguments(cfg)
    dataset = dataset_of(cfg)
    cases = select(dataset, cfg.cases, list(cfg.actions), cfg.seed)
    # the output folder is made once the dataset and its cases are known to be usable, so a
    # wrong data=, split= or actions= leaves no empty folder behind
    if cfg.executor == "ray":
        connect_ray(cfg.ray_address, cfg.workers)   # an address that does not answer: now
    out = writable_dir(cfg.out)
    writable_dir(out / "motions")
    check_settings(out, cfg)
    path = out / "cases.jsonl"
    done = {(r["run"], r["case"]) for r in read_records(path, repair=True)}
    mine = [c for c in cases if c.index % cfg.shard_count == cfg.shard_index]
    jobs = [(cfg, c, run) for run in range(cfg.runs) for c in mine if (run, c.index) not in done]
    print(f"hsi evaluate: {cfg.generator} on {len(cases)} cases of {cfg.data} ({cfg.split}), "
          f"shard {cfg.shard}: {len(mine)} cases x {cfg.runs} run(s), {len(jobs)} to do, "
          f"{cfg.per_case} sample(s) each, protocol {cfg.protocol}, executor {cfg.executor} "
          f"({cfg.workers} worker(s))", flush=True)
    t0, n = time.perf_counter(), 0

    def sink(records: list[dict]) -> None:
        nonlocal n
        append(path, records)
        n += 1
        if cfg.progress and (n % 10 == 0 or n == len(jobs)):
            rate = n / max(time.perf_counter() - t0, 1e-9)
            print(f"  {n}/{len(jobs)} cases, {rate:.2f} cases/s", flush=True)

    execute(jobs, cfg.executor, cfg.workers, cfg.ray_address, sink)
    wall = time.perf_counter() - t0
    records = read_records(path)
    tab = finish(out, records, cfg.settings(), dataset, cfg.worst,
                 pictures=cfg.shard_count == 1)
    tab["wall_s"] = round(wall, 1)
    write_atomic(out / "timing.json", json.dumps({"cases_run": len(jobs), "wall_s": wall,
                                                  "workers": cfg.workers,
                                                  "executor": cfg.executor}, indent=2) + "\n")
    print((out / "table.md").read_text())
    return tab


def check_arguments(cfg: EvaluateConfig) -> None:
    """Entry checks of `hsi evaluate`, before a case runs or a folder is made: data= is a
    folder, the output can be made, and the evaluator that retrieval reads at the very end
    exists (it used to fail after every case had run)."""
    from msq_hsi.atomic import check_folder
    from msq_hsi.paths import checkpoint_path

    data = Path(cfg.data)
    if data.exists() and not data.is_dir():
        raise NotADirectoryError(f"data={cfg.data} is a file; expected a dataset folder")
    check_folder(cfg.out)
    if cfg.retrieval:
        config = checkpoint_path(cfg.evaluator) / "config.json"
        kind = _json_file(config, "evaluator=").get("format") if config.is_file() else None
        if kind != "msq-eval":
            what = "no config.json there" if kind is None else f"this folder is {kind!r}"
            raise FileNotFoundError(f"evaluator={cfg.evaluator}: {what}; expected a text-motion "
                                    "evaluator (\"msq-eval\", e.g. checkpoints/msq-eval), or "
                                    "retrieval=false")


def _json_file(path: Path, what: str) -> dict[str, Any]:
    """A JSON object file of an argument, or a ValueError naming the file (json's own message
    names neither the file nor the argument)."""
    try:
        value = json.loads(path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ValueError(f"{what} {path}: not a readable JSON file ({err})") from None
    if not isinstance(value, dict):
        raise ValueError(f"{what} {path}: expected a JSON object")
    return value


def merge(cfg: MergeConfig) -> dict[str, Any]:
    from hsi.evaluate.run import SETTINGS, read_records
    from msq_hsi.atomic import check_folder

    if not cfg.inputs:
        raise ValueError("merge needs inputs=[DIR,DIR,...]: the shard folders")
    if cfg.worst < 0:
        raise ValueError(f"worst={cfg.worst}: expected >= 0 cases (0 = no worst-case sheet)")
    for folder in map(Path, cfg.inputs):  # every input checked before the output is made
        spath = folder / "settings.json"
        if not spath.is_file():
            raise FileNotFoundError(f"{folder}: no settings.json (not an `hsi evaluate` folder)")
        _json_file(spath, "inputs=")
    check_folder(cfg.out)
    out = writable_dir(cfg.out)
    settings = None
    records: dict[tuple, dict] = {}
    for folder in map(Path, cfg.inputs):
        spath = folder / "settings.json"
        s = _json_file(spath, "inputs=")
        if settings is None:
            settings = s
        diff = [k for k in SETTINGS if s.get(k) != settings.get(k)]
        if diff:
            raise ValueError(f"{folder} was made with other settings than {cfg.inputs[0]}: "
                             + ", ".join(f"{k} ({s.get(k)!r} vs {settings.get(k)!r})"
                                         for k in diff))
        for r in read_records(folder / "cases.jsonl"):
            records[(r["row"], r["run"], r["case"], r.get("sample", 0))] = r
        (out / "motions").mkdir(exist_ok=True)
        for m in (folder / "motions").glob("*.npz"):
            target = out / "motions" / m.name
            if not target.exists():
                target.write_bytes(m.read_bytes())
    assert settings is not None
    write_atomic(out / "settings.json", json.dumps(settings, indent=2) + "\n")
    merged = sorted(records.values(), key=lambda r: (r["row"], r["run"], r["case"],
                                                     r.get("sample", 0)))
    write_atomic(out / "cases.jsonl", "".join(json.dumps(r) + "\n" for r in merged))
    dataset = None
    if cfg.worst > 0:
        from hsi.synth.humanise import open_dataset

        try:
            dataset = open_dataset(settings["data"], settings["format"], settings["split"])
        except (OSError, ValueError):
            dataset = None   # a real dataset needs scannet=: no worst-case sheet then
    tab = finish(out, merged, settings, dataset, cfg.worst)
    print((out / "table.md").read_text())
    return tab


def compare(cfg: CompareConfig) -> str:
    from hsi.evaluate.table import compare as side_by_side

    tabs = []
    for folder in (cfg.a, cfg.b):
        path = Path(folder) / "table.json"
        if not path.is_file():
            raise FileNotFoundError(f"{folder}: no table.json (run hsi evaluate there first)")
        tabs.append(_json_file(path, "a=" if folder == cfg.a else "b="))
    if cfg.out:
        check_output(cfg.out, "out")
    text = side_by_side(*tabs)
    if cfg.out:
        write_atomic(cfg.out, text)
    print(text)
    return text


def main(overrides: list[str]) -> Any:
    from msq.config import compose

    args = list(overrides)
    if args and args[0] == "merge":
        return merge(compose("hsi_evaluate_merge", args[1:], MergeConfig))
    if args and args[0] == "compare":
        return compare(compose("hsi_evaluate_compare", args[1:], CompareConfig))
    return evaluate(compose("hsi_evaluate", args, EvaluateConfig))


if __name__ == "__main__":
    main(sys.argv[1:])
