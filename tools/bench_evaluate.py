"""Speed of `hsi evaluate`: one run over the cases, then the same cases in `--shards` shards run
one after another (as a job array would), each a new process, and their merge.

    python tools/bench_evaluate.py [--data outputs/synth200] [--split test] [--cases 1024]
                                   [--shards 2] [--out outputs/bench_evaluate] [-- KEY=VALUE ...]

Prints the wall time of the single run (the whole command: start-up, model loads, the cases and
the table), cases per second, where the cases' time went (from each case's `timing` record:
loading the scene and ground truth, scoring the ground truth, the pipeline by stage, scoring
the generated motion, writing it), and the shards' summed wall time, with and without the
merge (which draws the plots and worst-case sheet a shard leaves out), against the single run;
it checks that the merged table equals the single run's.
Extra `KEY=VALUE` settings go to every `hsi evaluate` call (e.g. `workers=2`).
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from benchlib import print_table  # noqa: E402


def _evaluate(args: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "hsi.cli", "evaluate", *args, "progress=false"],
                   check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def _merge(parts: list[Path], out: Path) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "hsi.cli", "evaluate", "merge",
                    "inputs=[" + ",".join(str(p) for p in parts) + "]", f"out={out}"],
                   check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def _figures(x):
    """A table without wall times, NaN as None (equal tables compare equal)."""
    if isinstance(x, dict):
        return {k: _figures(v) for k, v in x.items() if not k.startswith("wall_s")}
    if isinstance(x, float) and x != x:
        return None
    return x


def _shares(folder: Path) -> tuple[int, dict[str, float]]:
    cases, total = 0, {}
    for line in (folder / "cases.jsonl").read_text().splitlines():
        rec = json.loads(line)
        if "timing" in rec:
            cases += 1
            for k, v in rec["timing"].items():
                total[k] = total.get(k, 0.0) + v
    return cases, total


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default="outputs/synth200")
    ap.add_argument("--split", default="test")
    ap.add_argument("--cases", type=int, default=1024)
    ap.add_argument("--shards", type=int, default=2)
    ap.add_argument("--out", default="outputs/bench_evaluate")
    ap.add_argument("extra", nargs="*", help="more hsi evaluate settings (KEY=VALUE)")
    a = ap.parse_args()
    out = Path(a.out)
    shutil.rmtree(out, ignore_errors=True)
    common = [f"data={a.data}", f"split={a.split}", f"cases={a.cases}", *a.extra]
    single = _evaluate([*common, f"out={out / 'single'}"])
    shard_walls = [_evaluate([*common, f"out={out / f'shard{i}'}", f"shard={i}/{a.shards}"])
                   for i in range(a.shards)]
    merge_wall = _merge([out / f"shard{i}" for i in range(a.shards)], out / "merged")
    same = _figures(json.loads((out / "merged" / "table.json").read_text())) == _figures(
        json.loads((out / "single" / "table.json").read_text()))
    n, parts = _shares(out / "single")
    tab = json.loads((out / "single" / "table.json").read_text())
    gen = next(k for k in tab["rows"] if k != "Real")
    row = tab["rows"][gen]["all"]
    busy = sum(v for k, v in parts.items() if not k.startswith("stage_"))
    rows = [["cases (failed)", f"{row['cases']} ({row['failed']})"],
            ["single run wall (s)", f"{single:.1f}"],
            ["cases / s (whole command)", f"{n / single:.3f}"],
            ["time in the cases (s)", f"{busy:.1f}"]]
    for k in ("load_s", "real_s", "pipeline_s", "score_s", "save_s"):
        rows.append([f"  {k[:-2]} share", f"{100 * parts.get(k, 0.0) / busy:.1f} %"])
    for k, v in parts.items():
        if k.startswith("stage_"):
            rows.append([f"    pipeline: {k[6:-2]}", f"{v / n:.3f} s / case"])
    rows.append(["start-up, table, plots (s)", f"{single - busy:.1f}"])
    rows.append([f"{a.shards} shards, summed wall (s)",
                 f"{sum(shard_walls):.1f} ({', '.join(f'{w:.1f}' for w in shard_walls)}): "
                 f"{100 * (sum(shard_walls) / single - 1):+.1f} % vs single"])
    rows.append(["+ merge (s)", f"{merge_wall:.1f}: shards + merge "
                 f"{100 * ((sum(shard_walls) + merge_wall) / single - 1):+.1f} % vs single"])
    rows.append(["merged table == single table", str(same)])
    print_table(f"hsi evaluate: {gen} on {a.data} ({a.split})", ["figure", "value"], rows)


if __name__ == "__main__":
    main()
