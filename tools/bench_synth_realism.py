"""Synthetic motion beside real mocap: does the procedural synthesis land within the real range?

    python tools/bench_synth_realism.py [--walks 20] [--seed 0] [--cmu ../shared/data/cmu]

Sections (one function each, a table list per section; `main` prints them all):
- walking: `walking_tables` - 20 seeded synthetic walks (straight, curved arcs and A* paths in
  the demo living room) beside the real walking takes 131_01 and 131_02 (CMU, 120 fps, resampled
  to 30 fps, walking phase detected by speed: `hsi.synth.quality.walking_phase`), gait figures of
  `hsi.synth.quality.gait_metrics`; then the quality checks over every synthetic walk, with the
  real takes' acceleration percentiles that set the acceleration bound.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from benchlib import print_table  # noqa: E402

from hsi.synth.parametric_body import BodyShape  # noqa: E402
from hsi.synth.quality import (  # noqa: E402
    MAX_ACCELERATION,
    accelerations,
    check_motion,
    gait_metrics,
)
from hsi.synth.realism import sit_lie_tables  # noqa: E402
from hsi.synth.walk import synth_walk  # noqa: E402
from msq.motion import Motion  # noqa: E402

DEFAULT_CMU = Path(__file__).resolve().parents[2] / "shared/data/cmu"
REAL_WALKS = ("131_01", "131_02")
Table = tuple[str, list[str], list[list[object]]]

# (key, label, unit, scale for printing, decimals)
WALK_METRICS = (
    ("speed", "speed", "m/s", 1.0, 2),
    ("cadence", "cadence", "steps/min", 1.0, 0),
    ("step_length", "step length", "m", 1.0, 2),
    ("knee_swing_max", "knee flexion, max in swing", "deg", 1.0, 0),
    ("knee_stance_min", "knee flexion, min in stance", "deg", 1.0, 0),
    ("hip_range", "hip (thigh) flexion range", "deg", 1.0, 0),
    ("pelvis_osc", "pelvis vertical oscillation", "cm", 100.0, 1),
    ("toe_clearance", "toe clearance at mid-swing", "cm", 100.0, 1),
    ("ankle_lift", "ankle lift, peak in swing", "cm", 100.0, 1),
)


# -- walking --------------------------------------------------------------------------------------
def real_walk(cmu_dir: Path, take: str) -> Motion:
    """A real walking take at 30 fps (the 131 takes' header rate of 120 fps is right)."""
    from msq.io import load_bvh

    return load_bvh(cmu_dir / f"{take}.bvh").resample(30.0)


def walk_paths(n: int, seed: int) -> list[np.ndarray]:
    """`n` seeded paths `(N, 2)`: straight lines, circular arcs after a straight lead, and A*
    paths (`scenes.navigation.plan_path`) between free points of the demo living room."""
    rng = np.random.default_rng(seed)
    grid = None
    paths = []
    for i in range(n):
        kind = i % 3
        if kind == 0:
            length, yaw = rng.uniform(3.0, 5.0), rng.uniform(-np.pi, np.pi)
            paths.append(np.array([[0.0, 0.0], [-np.sin(yaw) * length, np.cos(yaw) * length]]))
        elif kind == 1:
            paths.append(arc_path(rng.uniform(1.2, 3.0),
                                  rng.uniform(np.pi / 3, 2 * np.pi / 3) * rng.choice([-1, 1])))
        else:
            if grid is None:
                from scenes.demo import demo_scene
                from scenes.navigation import OccupancyGrid

                grid = OccupancyGrid.from_scene(demo_scene("demo:living_room"))
            paths.append(_astar_path(grid, rng))
    return paths


def arc_path(radius: float, sweep: float, lead: float = 1.0) -> np.ndarray:
    """A path `(N, 2)`: `lead` m straight along +y, a circular arc of `radius` turning `sweep`
    radians (+ = left, counter-clockwise), then `lead` m straight on."""
    a = np.linspace(0.0, abs(sweep), 40)
    side = 1.0 if sweep > 0 else -1.0
    arc = np.stack([side * radius * (np.cos(a) - 1.0), lead + radius * np.sin(a)], axis=1)
    end_dir = np.array([-side * np.sin(abs(sweep)), np.cos(sweep)])
    return np.vstack([[0.0, 0.0], arc, arc[-1] + lead * end_dir])


def _astar_path(grid, rng: np.random.Generator, min_length: float = 2.5) -> np.ndarray:
    from scenes.navigation import NoPathError, path_length, plan_path

    free = np.argwhere(grid.free)
    for _ in range(200):
        a, b = grid.centre_of(free[rng.integers(len(free), size=2)])
        if np.linalg.norm(b - a) < min_length:
            continue
        try:
            path = plan_path(grid, a, b)
        except NoPathError:
            continue
        if path_length(path) >= min_length:
            return path
    raise RuntimeError("no A* path of 2.5 m found in the demo living room")


def synthetic_walks(n: int = 20, seed: int = 0) -> list[Motion]:
    """`n` seeded synthetic walks, each with its own sampled body and style."""
    out = []
    for i, path in enumerate(walk_paths(n, seed)):
        rng = np.random.default_rng([seed, i])
        out.append(synth_walk(path, BodyShape.sample(rng), rng))
    return out


def _fmt(value: float, scale: float, decimals: int) -> str:
    return "n/a" if not np.isfinite(value) else f"{value * scale:.{decimals}f}"


def walking_tables(cmu_dir: Path | None, n: int = 20, seed: int = 0) -> list[Table]:
    """The realism table (synthetic vs 131_01 vs 131_02) and the quality table."""
    walks = synthetic_walks(n, seed)
    synth = [gait_metrics(m.joints, m.fps, foot_heights=m.meta["foot_heights"]) for m in walks]
    real: dict[str, dict[str, float]] = {}
    real_acc: dict[str, float] = {}
    if cmu_dir is not None and cmu_dir.is_dir():
        for take in REAL_WALKS:
            motion = real_walk(cmu_dir, take)
            real[take] = gait_metrics(motion.joints, motion.fps)
            real_acc[take] = float(np.percentile(accelerations(motion.joints, motion.fps), 99))
    rows = []
    for key, label, unit, scale, dec in WALK_METRICS:
        values = np.array([s[key] for s in synth])
        lo_hi = [real[t][key] for t in real]
        row = [f"{label} ({unit})", _fmt(float(np.nanmedian(values)), scale, dec),
               f"{_fmt(np.nanpercentile(values, 10), scale, dec)} - "
               f"{_fmt(np.nanpercentile(values, 90), scale, dec)}"]
        row += [_fmt(real[t][key], scale, dec) for t in real]
        if lo_hi:
            lo, hi = min(lo_hi), max(lo_hi)
            inside = (values >= lo) & (values <= hi)
            med = float(np.nanmedian(values))
            row.append(f"{'yes' if lo <= med <= hi else 'NO'} ({inside.mean() * 100:.0f} %)")
        rows.append(row)
    header = ["metric", f"synthetic median (n={n})", "synthetic p10 - p90", *real,
              "median within real range (share of walks)"]
    reports = [check_motion(m.joints, m.fps, foot_heights=m.meta["foot_heights"])
               for m in walks]
    q = [
        ["bone length std, max over bones (mm)", "< 1",
         f"{max(r.bone_std_max for r in reports) * 1e3:.4f}"],
        ["planted foot height above the floor, max abs (cm)", "<= 2",
         f"{max(r.planted_height_max for r in reports) * 100:.2f}"],
        ["sliding per stance, max (cm)", "< 3",
         f"{max(r.sliding_max for r in reports) * 100:.2f}"],
        ["stances checked", "", str(sum(r.num_stances for r in reports))],
        ["knee flexion range (deg)", "[-2, 150]",
         f"{min(r.limits['knee_min_deg'] for r in reports):.1f} .. "
         f"{max(r.limits['knee_max_deg'] for r in reports):.1f}"],
        ["elbow flexion range (deg)", "[-2, 150]",
         f"{min(r.limits['elbow_min_deg'] for r in reports):.1f} .. "
         f"{max(r.limits['elbow_max_deg'] for r in reports):.1f}"],
        ["max joint acceleration, max over walks (m/s^2)", f"<= {MAX_ACCELERATION:.0f}",
         f"{max(r.acceleration_max for r in reports):.1f}"],
        ["walks passing every check", f"{n}", str(sum(r.passed for r in reports))],
    ]
    q += [[f"real {t}: 99th percentile of the max joint acceleration (m/s^2)", "", f"{a:.1f}"]
          for t, a in real_acc.items()]
    return [("walking realism: synthetic vs real CMU walking takes (30 fps)", header, rows),
            ("walking quality checks over the synthetic walks", ["check", "threshold", "value"],
             q)]


SECTIONS: dict[str, Callable[[argparse.Namespace], list[Table]]] = {
    "walking": lambda args: walking_tables(args.cmu, args.walks, args.seed),
    "sit_lie": lambda args: sit_lie_tables(args.cmu, 12, args.seed),
}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--walks", type=int, default=20, help="number of synthetic walks")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--cmu", type=Path, default=DEFAULT_CMU, help="folder of the CMU takes")
    parser.add_argument("--sections", nargs="*", default=list(SECTIONS), choices=list(SECTIONS))
    args = parser.parse_args(argv)
    if not args.cmu.is_dir():
        print(f"note: {args.cmu} is absent; real columns are left out\n")
    for name in args.sections:
        for title, header, rows in SECTIONS[name](args):
            print_table(title, header, rows)
            print()


if __name__ == "__main__":
    main()
