"""`hsi evaluate`: a generator over a benchmark's cases, resumable, sharded, in parallel.

    hsi evaluate data=DIR generator=control out=DIR [cases=1024 samples= runs= protocol=
                 actions=[...] shard=i/n workers=N executor=local|ray ray_address=...]

Per case and run (`case_records`): the case's scene and ground-truth motion from the dataset,
the protocol's scene points (`hsi.evaluate.figures`), the pipeline (`hsi.pipeline.run`) on the
case's instruction from the ground truth's start (a stand-up's start is its end: where it walks
to), every sample scored in the scene frame, the case's APD over `apd_samples` samples for the
first `apd_cases` cases, and, in run 0, the ground-truth motion scored the same way (the "Real"
row). Each generated motion is kept in `out/motions/` (retrieval and the worst-case sheet read
them). A case that cannot be generated (its sentence grounds to nothing, its scene file is
missing, no path) is a failed record with the reason; the run goes on and the table counts it.

Files: `out/settings.json` (the settings that decide the figures; a rerun or a merge with other
values is refused naming the setting), `out/cases.jsonl` (one line per case, sample and row; the
lines of one case are appended in one write, the last one marked `"end": true`), then the table
(`hsi.evaluate.table`). Resuming: cases whose end line is present are skipped; the lines of a
case cut short (a kill mid-write) are dropped. Per-case seeds depend on (seed, run, case) alone,
so the records, and the table, do not depend on shards, workers, the executor or interruptions.
"""

from __future__ import annotations

import json
import os
import time
import traceback
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hsi.evaluate.cases import Case
from hsi.evaluate.figures import PROTOCOLS, apd, case_points, figures
from msq_hsi.atomic import write_atomic

SETTINGS = ("data", "format", "split", "generator", "hooks", "hook_options", "pipeline",
            "cases", "samples", "runs", "protocol", "actions", "seed", "apd_samples",
            "apd_cases", "real", "evaluator", "retrieval")


@dataclass
class EvaluateConfig:
    """configs/hsi_evaluate.yaml (comments there)."""

    data: str = "outputs/synth200"
    format: str = "auto"
    scannet: str | None = None
    smplx: str | None = None
    allow_pickle: bool = False
    split: str = "test"
    generator: str = "control"
    hooks: list[str] = field(default_factory=list)
    hook_options: dict[str, dict[str, Any]] = field(default_factory=dict)
    pipeline: dict[str, Any] = field(default_factory=dict)
    cases: int = 1024
    samples: int | None = None
    runs: int = 1
    protocol: str = "afford_motion"
    actions: list[str] = field(default_factory=lambda: ["walk", "sit", "stand up", "lie"])
    seed: int = 2023
    apd_samples: int = 20
    apd_cases: int = 32
    real: bool = True
    evaluator: str = "checkpoints/msq-eval"
    retrieval: bool = True
    out: str = "outputs/evaluate"
    shard: str = "0/1"
    workers: int = 1
    executor: str = "local"
    ray_address: str | None = None
    worst: int = 8
    progress: bool = True

    def __post_init__(self) -> None:
        if self.protocol not in PROTOCOLS:
            raise ValueError(f"protocol={self.protocol!r}: expected one of {list(PROTOCOLS)}")
        if self.executor not in ("local", "ray"):
            raise ValueError(f"executor={self.executor!r}: expected local or ray")
        for name in ("cases", "runs", "workers", "apd_samples"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name}={getattr(self, name)}: expected at least 1")
        if self.samples is not None and self.samples < 1:
            raise ValueError(f"samples={self.samples}: expected at least 1 (or null: the "
                             "protocol's)")
        if self.apd_cases < 0:
            raise ValueError(f"apd_cases={self.apd_cases}: expected >= 0")
        if self.apd_cases > 0 and self.apd_samples < 2:  # APD of one sample is 0 by definition
            raise ValueError(f"apd_samples={self.apd_samples}: expected at least 2 samples "
                             f"per case for APD (apd_cases={self.apd_cases})")
        if self.worst < 0:
            raise ValueError(f"worst={self.worst}: expected >= 0 cases (0 = no worst-case "
                             "sheet)")
        self.shard_index, self.shard_count = parse_shard(self.shard)

    @property
    def per_case(self) -> int:
        return int(self.samples or PROTOCOLS[self.protocol].samples)

    def settings(self) -> dict[str, Any]:
        values = asdict(self)
        values["samples"] = self.per_case
        return {k: values[k] for k in SETTINGS}


def parse_shard(text: str) -> tuple[int, int]:
    try:
        i, n = (int(v) for v in str(text).split("/"))
    except ValueError:
        raise ValueError(f"shard={text!r}: expected i/n with 0 <= i < n, e.g. shard=0/4") \
            from None
    if not 0 <= i < n:
        raise ValueError(f"shard={text!r}: expected i/n with 0 <= i < n")
    return i, n


# -- one case -----------------------------------------------------------------------------------
def dataset_of(cfg: EvaluateConfig) -> Any:
    from hsi.synth.humanise import shared_dataset

    return shared_dataset(str(cfg.data), cfg.format, cfg.split, scannet=cfg.scannet,
                          smplx=cfg.smplx, allow_pickle=cfg.allow_pickle)


def case_seed(seed: int, run: int, index: int) -> int:
    return int(np.random.SeedSequence([seed, run, index]).generate_state(1)[0] % (2 ** 31))


def _start(scene: Any, gt: np.ndarray, action: str) -> list[float] | None:
    """The ground truth's start (a stand-up: its end), moved to the nearest free floor within
    1 m (the planner keeps a body margin the data engine's placement does not need); None, the
    planner's own choice, when there is none."""
    from hsi.planners import grid_of
    from scenes.navigation import NavigationError

    xy = np.asarray(gt[-1 if action == "stand up" else 0, 0, :2], np.float64)
    grid = grid_of(scene)
    if not grid.is_free(xy[None])[0]:
        try:
            xy = grid.nearest_free(xy, max_distance=1.0)
        except NavigationError:
            return None
    return [float(xy[0]), float(xy[1])]


def _save_motion(folder: Path, name: str, joints: np.ndarray, fps: float, text: str) -> str:
    from msq.motion import Motion

    Motion(np.asarray(joints, np.float32), fps, text=text).save(folder / f"{name}.npz")
    return f"{name}.npz"


def case_records(cfg: EvaluateConfig, case: Case, run: int) -> list[dict[str, Any]]:
    """Every record of one case in one run (module docstring); never raises for a case."""
    from hsi.pipeline import PipelineConfig
    from hsi.pipeline import run as run_pipeline

    proto = PROTOCOLS[cfg.protocol]
    base = {"run": run, "case": case.index, "motion_id": case.motion_id,
            "scene_id": case.scene_id, "action": case.action, "text": case.text,
            "target_id": case.target_id}
    seed = case_seed(cfg.seed, run, case.index)
    motions = Path(cfg.out) / "motions"
    t0 = time.perf_counter()
    try:
        sample = dataset_of(cfg)[case.row]
        scene = sample.scene
        gt = np.asarray(sample.motion.joints, np.float64)
        points = case_points(scene, gt, proto, seed)
    except Exception as err:  # a missing or unreadable scene / motion file: a failed case
        reason = f"{type(err).__name__}: {err}"
        rows = (["real"] if cfg.real and run == 0 else []) + [cfg.generator]
        failed = [{**base, "row": row, "sample": 0, "ok": False, "error": reason}
                  for row in rows]
        failed[-1]["end"] = True
        return failed
    t_load = time.perf_counter()
    records = []
    if cfg.real and run == 0:
        f = figures(gt, sample.motion.fps, points, case.target_id, case.action, scene, proto)
        records.append({**base, "row": "real", "sample": 0, "ok": True, **f,
                        "motion": _save_motion(motions, f"real_{case.index:05d}", gt,
                                               sample.motion.fps, case.text)})
    t_pipe = time.perf_counter()
    k = cfg.per_case
    draw = max(k, cfg.apd_samples) if case.index < cfg.apd_cases else k
    extra = {}
    if cfg.pipeline.get("affordance") == "oracle" and not cfg.pipeline.get("affordance_motion"):
        # the oracle ablation: stage 1's map replaced by the case's ground-truth map
        extra["affordance_motion"] = str(motions / _save_motion(
            motions, f"real_{case.index:05d}", gt, sample.motion.fps, case.text))
    try:
        pcfg = PipelineConfig(**{**cfg.pipeline, **extra, "scene": case.scene_id,
                                 "text": case.text, "start": _start(scene, gt, case.action),
                                 "seed": seed, "num": draw, "generator": cfg.generator,
                                 "hooks": list(cfg.hooks), "hook_options": cfg.hook_options})
        result = run_pipeline(pcfg, scene=scene)
    except Exception as err:  # grounding, planning or generation failed: recorded, not raised
        first = traceback.format_exception_only(type(err), err)[-1].strip()
        return records + [{**base, "row": cfg.generator, "sample": 0, "ok": False,
                           "error": first, "wall_s": time.perf_counter() - t0, "end": True}]
    t_gen = time.perf_counter()
    spread = apd([m.joints for m in result.motions[:cfg.apd_samples]]) if draw > k else None
    timing = {"load_s": t_load - t0, "real_s": t_pipe - t_load, "pipeline_s": t_gen - t_pipe,
              "score_s": 0.0, "save_s": 0.0,
              **{f"stage_{stage}_s": v for stage, v in result.timings.items()}}
    made = []
    for s, m in enumerate(result.motions[:k]):
        t = time.perf_counter()
        f = figures(m.joints, m.fps, points, case.target_id, case.action, scene, proto)
        timing["score_s"] += time.perf_counter() - t
        t = time.perf_counter()
        name = _save_motion(motions, f"{cfg.generator}_r{run}_{case.index:05d}_{s}", m.joints,
                            m.fps, case.text)
        timing["save_s"] += time.perf_counter() - t
        made.append({**base, "row": cfg.generator, "sample": s, "ok": True, **f,
                     "grounded_id": result.grounding.target_id, "motion": name})
    wall = (time.perf_counter() - t0) / max(1, len(made))
    for rec in made:
        rec["wall_s"] = wall
    if spread is not None:
        made[0]["apd"] = spread
    # where the case's time went (the benchmark's shares); not a figure of the table
    made[-1]["timing"] = timing
    made[-1]["end"] = True
    return records + made


# -- the records file -------------------------------------------------------------------------
def read_records(path: Path, repair: bool = False) -> list[dict[str, Any]]:
    """The complete cases' records of `cases.jsonl` (module docstring); with `repair`, the
    file is rewritten without a torn last line and without the lines of unfinished cases."""
    if not path.is_file():
        return []
    lines = path.read_text().split("\n")
    recs = []
    for line in lines:
        if line.strip():
            try:
                recs.append(json.loads(line))
            except json.JSONDecodeError:
                continue  # the torn last line of an interrupted append
    done = {(r["run"], r["case"]) for r in recs if r.get("end")}
    keep = [r for r in recs if (r["run"], r["case"]) in done]
    if repair and len(keep) != len([ln for ln in lines if ln.strip()]):
        write_atomic(path, "".join(json.dumps(r) + "\n" for r in keep))
    return keep


def append(path: Path, records: list[dict[str, Any]]) -> None:
    """All lines of one case in one write, flushed to disk."""
    data = "".join(json.dumps(r, allow_nan=True) + "\n" for r in records).encode()
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        os.write(fd, data)
        os.fsync(fd)
    finally:
        os.close(fd)


def check_settings(out: Path, cfg: EvaluateConfig) -> None:
    """Write out/settings.json, or refuse a folder made with other settings (naming them)."""
    path = out / "settings.json"
    want = cfg.settings()
    if path.is_file():
        have = json.loads(path.read_text())
        diff = [k for k in SETTINGS if have.get(k) != want.get(k)]
        if diff:
            raise ValueError(f"out={out} holds an evaluation with other settings ("
                             + ", ".join(f"{k}: {have.get(k)!r} there, {want.get(k)!r} now"
                                         for k in diff)
                             + "); use another out= or the same settings")
    else:
        write_atomic(path, json.dumps(want, indent=2) + "\n")
