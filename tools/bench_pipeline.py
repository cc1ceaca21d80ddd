"""Speed of `hsi generate` and its figures on a fixed suite, with and without the rerank hook.

    python tools/bench_pipeline.py [--cold-runs 3] [--suite configs/suites/demo_rooms.yaml]
                                   [--rerank 8] [--limit N] [--threads 2]
                                   [--generator control|scene] [--follow none|plan]

1. Cold start: `hsi generate` in a new process each time (`--generator`, no render, the
   shipped bundle, demo:living_room, "sit on the sofa"): wall time of the whole process and the
   per-stage times the pipeline reports (load scene, ground, plan, crop, generate, hooks,
   score, export), each run and the median of `--cold-runs`; `--empty-cache` gives every run a
   fresh text-embedding cache (`msq.text`), so the text model is loaded each time.
2. The suite (configs/suites/demo_rooms.yaml: 20 instructions in each of the three demo rooms
   over sit / lie / walk to / stand up, each with the instance it must ground to): every case
   generated once with seed = its index, without hooks and with `hooks=[rerank]` (n candidates);
   mean goal distance, contact, non-collision, foot skating and the rerank cost, overall and
   per action. Rerank must lower its own objective (the cost of the chosen candidate against
   the first candidate, which is what the generator would have returned on its own).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import numpy as np  # noqa: E402
import yaml  # noqa: E402
from benchlib import print_table  # noqa: E402

from msq_hsi.paths import CHECKOUT  # noqa: E402

FIGURES = ("goal_distance", "contact", "non_collision", "foot_skating")


def cold(runs: int, empty_cache: bool, settings: list[str]) -> None:
    import os

    rows, walls, stages = [], [], []
    for k in range(runs):
        with tempfile.TemporaryDirectory() as tmp, tempfile.TemporaryDirectory() as cache:
            env = dict(os.environ, MSQ_HSI_CACHE=cache) if empty_cache else None
            t0 = time.perf_counter()
            proc = subprocess.run([str(CHECKOUT / ".venv" / "bin" / "hsi"), "generate",
                                   "scene=demo:living_room", "text=sit on the sofa",
                                   "start=[2.2,-1.4]", f"out={tmp}", *settings],
                                  capture_output=True,
                                  text=True, cwd=CHECKOUT, env=env)
            wall = time.perf_counter() - t0
            if proc.returncode:
                raise SystemExit(proc.stderr)
            rec = json.loads((Path(tmp) / "summary.json").read_text())
        walls.append(wall)
        stages.append(rec["timings_s"])
        rows.append([k, f"{wall:.2f}"] + [f"{rec['timings_s'].get(s, 0.0):.2f}" for s in
                                          ("load scene", "ground", "plan", "crop", "generate",
                                           "score", "export")])
    rows.append(["median", f"{statistics.median(walls):.2f}"] + [
        f"{statistics.median(s.get(n, 0.0) for s in stages):.2f}"
        for n in ("load scene", "ground", "plan", "crop", "generate", "score", "export")])
    state = "empty text cache" if empty_cache else "text embedding in the disk cache"
    print_table(f"hsi generate {' '.join(settings)}, cold (new process, no render, {state}), "
                "seconds",
                ["run", "process wall", "load scene", "ground", "plan", "crop", "generate",
                 "score", "export"], rows)
    print("\nThe rest of the process wall time is Python start-up and imports (torch, hydra, "
          "trimesh) and the bundle and text encoder loads inside 'generate'.\n")


def suite(path: Path, rerank: int, limit: int | None, generator: str, follow: str,
          footclean: bool = False) -> None:
    from hsi.hooks import Rerank
    from hsi.pipeline import PipelineConfig, run
    from scenes.demo import demo_scene

    cases = [(room, text, want) for room, items in yaml.safe_load(path.read_text()).items()
             for text, want in items][:limit]
    scenes = {room: demo_scene(room) for room in {c[0] for c in cases}}
    cost = Rerank().cost
    variants = [("none", []), ("rerank", ["rerank"])] + (
        [("footclean", ["footclean"])] if footclean else [])
    out: dict[str, list[dict]] = {name: [] for name, _ in variants}
    t0 = time.perf_counter()
    for i, (room, text, want) in enumerate(cases):
        for name, hooks in variants:
            cfg = PipelineConfig(scene=room, text=text, seed=i, hooks=hooks, generator=generator,
                                 follow=follow,
                                 hook_options={"rerank": {"n": rerank}})
            r = run(cfg, scene=scenes[room])
            if r.grounding.target_id != want:
                raise SystemExit(f"{room} {text!r} grounded to {r.grounding.target_id}, "
                                 f"the suite says {want}")
            rep = r.hooks.get("rerank", {})
            own = round(cost(r.scores[0]), 4)  # the hook reports costs to 4 decimals
            out[name].append({"action": r.grounding.action, **r.scores[0],
                              "cost": rep["chosen_cost"][0] if rep else own,
                              "first_cost": rep.get("first_cost", own),
                              "seconds": sum(r.timings.values())})
    wall = time.perf_counter() - t0

    def row(label: str, items: list[dict]) -> list[str]:
        return [label, str(len(items))] + [f"{np.mean([x[f] for x in items]):.4f}"
                                           for f in (*FIGURES, "cost")] + [
            f"{np.mean([x['seconds'] for x in items]):.2f}"]

    rows = []
    for name in out:
        items = out[name]
        rows.append(row(f"{name}: all", items))
        for action in ("sit", "lie", "walk", "stand up"):
            sub = [x for x in items if x["action"] == action]
            if sub:
                rows.append(row(f"{name}: {action}", sub))
    print_table(f"the suite {path.name} ({len(cases)} cases, generator={generator} follow="
                f"{follow}, rerank n="
                f"{rerank}), means", ["hooks: rows", "cases", *FIGURES, "rerank cost",
                                      "s/case"], rows)
    chosen = np.array([x["cost"] for x in out["rerank"]])
    first = np.array([x["first_cost"] for x in out["rerank"]])
    print(f"\nrerank objective: chosen {chosen.mean():.4f} vs first candidate {first.mean():.4f} "
          f"(lower in {int((chosen < first - 1e-9).sum())} of {len(first)} cases, never higher: "
          f"{bool((chosen <= first + 1e-9).all())}); suite wall {wall:.1f} s")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cold-runs", type=int, default=3)
    ap.add_argument("--suite", default=str(CHECKOUT / "configs" / "suites" / "demo_rooms.yaml"))
    ap.add_argument("--rerank", type=int, default=8)
    ap.add_argument("--limit", type=int, default=None)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--skip-cold", action="store_true")
    ap.add_argument("--skip-suite", action="store_true")
    ap.add_argument("--footclean", action="store_true",
                    help="a third suite row with the footclean hook")
    ap.add_argument("--generator", default="control")
    ap.add_argument("--follow", default="none", help="generator=scene: none | plan")
    ap.add_argument("--empty-cache", action="store_true",
                    help="a fresh text-embedding cache for every cold run")
    args = ap.parse_args()
    import torch

    torch.set_num_threads(args.threads)
    if not args.skip_cold:
        cold(args.cold_runs, args.empty_cache, [f"generator={args.generator}",
                                                f"follow={args.follow}"])
    if not args.skip_suite:
        suite(Path(args.suite), args.rerank, args.limit, args.generator, args.follow,
              args.footclean)


if __name__ == "__main__":
    main()
