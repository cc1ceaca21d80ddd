"""Rows and cells of the motion-task table (`msq.eval.tasks`): figures with their 95 %
half-widths, the h3d263 representation the evaluator reads, padding and the progress bar."""

from __future__ import annotations

import sys

import numpy as np

from msq.eval import metrics as M


def cell(mean: float, ci: float | None) -> dict[str, float | None]:
    """ci None: a single figure with no spread to report (one run, no shuffles)."""
    return {"mean": float(mean), "ci": None if ci is None else float(ci)}


def over_runs(runs: list[dict[str, float]]) -> dict[str, dict[str, float]]:
    """Per-run figures -> mean and 95% half-width over runs; with one run, the shuffles' CI."""
    keys = [k for k in runs[0] if not k.endswith("_ci") and k not in ("n", "batch_size")]
    if len(runs) == 1:
        return {k: cell(runs[0][k], runs[0].get(f"{k}_ci")) for k in keys}
    return {k: cell(*M.confidence_interval([r[k] for r in runs])) for k in keys}


def rep_h3d263(fps: float = 20.0):
    from msq.representation import get_representation

    return get_representation("h3d263", fps=fps)


def pad(clips: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    from msq.eval.evaluator import pad_features

    return pad_features(clips)


def progress(total: int, desc: str, on: bool):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="motion", disable=not on, dynamic_ncols=True,
                mininterval=1.0, file=sys.stderr)
