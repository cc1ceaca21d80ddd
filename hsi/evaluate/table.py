"""The HUMANISE table of an evaluation: rows (the generator, and "Real": the ground truth
scored the same way), overall and per action, each figure's mean over cases and samples per
run, then the mean and 95 % interval over runs (1.96 population std / sqrt(runs), as
HumanML3D's scripts; no interval with one run).

Figures: goal distance (m), contact (the protocol's threshold), contact at 0.05 m and at 0,
non-collision, floor penetration (max, m), foot skating (m/s), APD (m; the cases with
`apd_samples` samples), text-motion retrieval of the motions by their instructions (R@1, R@3 in
batches of 32 with the evaluator `msq-eval`, 20 fps h3d263 of each motion; the evaluator was
trained on motion captions, not on scene instructions: compare rows with each other), wall time
per motion (s), and the counts of cases and of failed cases (with their reasons).

`table(records, settings)` -> the JSON table; `write_table(out, ...)` writes `table.json` and
`table.md`; `merge` combines shard folders (identical settings required) into one table, the
same as one run's; `compare(a, b)` puts two tables side by side with the difference and
whether the 95 % intervals overlap.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from msq_hsi.atomic import write_atomic

FIGURES = ("goal_distance", "contact", "contact_005", "contact_000", "non_collision",
           "floor_penetration_max", "foot_skating", "apd", "r1", "r3", "wall_s")
LABELS = {"goal_distance": "goal distance (m) ↓", "contact": "contact ↑",
          "contact_005": "contact 0.05 m ↑", "contact_000": "contact 0 m ↑",
          "non_collision": "non-collision ↑", "floor_penetration_max": "floor pen. (m) ↓",
          "foot_skating": "skating (m/s) ↓", "apd": "APD (m) →", "r1": "R@1 ↑", "r3": "R@3 ↑",
          "wall_s": "s / motion"}


def interval(values: Sequence[float]) -> tuple[float, float | None]:
    v = np.asarray([x for x in values if x is not None and not math.isnan(x)], np.float64)
    if v.size == 0:
        return float("nan"), None
    return float(v.mean()), (float(1.96 * v.std() / math.sqrt(v.size)) if v.size > 1 else None)


def retrieval(records: list[dict[str, Any]], motions: Path, evaluator: Any) -> dict[str, float]:
    """R@1 and R@3 of the records' motions by their instructions (batches of 32)."""
    from msq.eval import metrics as M
    from msq.motion import Motion
    from msq.representation import get_representation

    rep = get_representation("h3d263", fps=20.0)
    feats, lengths, texts = [], [], []
    for r in records:
        m = Motion.load(motions / r["motion"]).resample(20.0)
        f = rep.encode(m.joints)[:196]
        feats.append(f)
        lengths.append(len(f))
        texts.append(r["text"])
    if len(feats) < 32:
        return {"r1": float("nan"), "r3": float("nan")}
    pad = np.zeros((len(feats), max(lengths), 263), np.float32)
    for i, f in enumerate(feats):
        pad[i, :len(f)] = f
    m_emb = evaluator.embed_motion(pad, lengths)
    t_emb = evaluator.embed_text(texts)
    ids = {t: i for i, t in enumerate(dict.fromkeys(texts))}   # the same sentence twice: no rival
    rp = M.r_precision(m_emb, t_emb, batch_size=32, rng=np.random.default_rng(0),
                       text_ids=[ids[t] for t in texts])
    return {"r1": float(rp["top1"]), "r3": float(rp["top3"])}


def _row(records: list[dict[str, Any]], runs: list[int], extra: dict[int, dict]) -> dict:
    ok = [r for r in records if r.get("ok")]
    out: dict[str, Any] = {"cases": len({(r["run"], r["case"]) for r in records}),
                           "failed": len({(r["run"], r["case"]) for r in records
                                          if not r.get("ok")}),
                           "motions": len(ok)}
    for f in FIGURES:
        per_run = []
        for run in runs:
            if f in ("r1", "r3"):
                per_run.append(extra.get(run, {}).get(f, float("nan")))
                continue
            vals = [r[f] for r in ok if r["run"] == run and r.get(f) is not None
                    and not math.isnan(r[f])]   # a figure a motion has no value for
            per_run.append(float(np.mean(vals)) if vals else float("nan"))
        out[f], out[f"{f}_ci"] = interval(per_run)
    reasons = Counter(r.get("error", "") for r in records if not r.get("ok"))
    if reasons:
        out["failures"] = dict(reasons.most_common(5))
    return out


def table(records: list[dict[str, Any]], settings: dict[str, Any], motions: Path | None = None,
          evaluator: Any = None) -> dict[str, Any]:
    """The JSON table of the records (module docstring)."""
    rows: dict[str, Any] = {}
    names = sorted({r["row"] for r in records}, key=lambda n: (n != "real", n))
    for name in names:
        recs = sorted((r for r in records if r["row"] == name),
                      key=lambda r: (r["run"], r["case"], r.get("sample", 0)))
        runs = sorted({r["run"] for r in recs})
        extra = {}
        if evaluator is not None and motions is not None and settings.get("retrieval"):
            extra = {run: retrieval([r for r in recs if r["run"] == run and r.get("ok")],
                                    motions, evaluator) for run in runs}
        entry = {"all": _row(recs, runs, extra), "runs": len(runs)}
        for action in sorted({r["action"] for r in recs}):
            entry[action] = _row([r for r in recs if r["action"] == action], runs, {})
        rows["Real" if name == "real" else name] = entry
    return {"settings": settings, "rows": rows}


def _cell(row: dict[str, Any], f: str) -> str:
    v, ci = row.get(f), row.get(f"{f}_ci")
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "—"
    digits = 4 if f in ("non_collision",) else 3
    return f"{v:.{digits}f}" + (f" ± {ci:.{digits}f}" if ci is not None else "")


def markdown(tab: dict[str, Any]) -> str:
    s = tab["settings"]
    head = [f"`{s['generator']}` on {s['data']} ({s['split']}), protocol {s['protocol']}, "
            f"{s['samples']} sample(s) per case, {s['runs']} run(s), seed {s['seed']}.", "",
            "| row | cases (failed) | " + " | ".join(LABELS[f] for f in FIGURES) + " |",
            "|---|---|" + "---|" * len(FIGURES)]
    lines = list(head)
    for name, entry in tab["rows"].items():
        a = entry["all"]
        lines.append(f"| {name} | {a['cases']} ({a['failed']}) | "
                     + " | ".join(_cell(a, f) for f in FIGURES) + " |")
    lines += ["", "Per action:", "", "| row | action | cases (failed) | "
              + " | ".join(LABELS[f] for f in FIGURES[:7]) + " |",
              "|---|---|---|" + "---|" * 7]
    for name, entry in tab["rows"].items():
        for action, row in entry.items():
            if action in ("all", "runs"):
                continue
            lines.append(f"| {name} | {action} | {row['cases']} ({row['failed']}) | "
                         + " | ".join(_cell(row, f) for f in FIGURES[:7]) + " |")
    fails = {n: e["all"].get("failures") for n, e in tab["rows"].items()
             if e["all"].get("failures")}
    if fails:
        lines += ["", "Failures (most common reasons):"]
        lines += [f"- {n}: " + "; ".join(f"{k} ({v})" for k, v in f.items())
                  for n, f in fails.items()]
    return "\n".join(lines) + "\n"


def write_table(out: Path, tab: dict[str, Any]) -> None:
    write_atomic(out / "table.json", json.dumps(tab, indent=2, allow_nan=True) + "\n")
    write_atomic(out / "table.md", markdown(tab))


def compare(a: dict[str, Any], b: dict[str, Any]) -> str:
    """Markdown: each row's overall figures of table a and b, b - a, and whether the 95 %
    intervals overlap (no interval: "—")."""
    lines = ["| row | figure | a | b | b - a | intervals overlap |", "|---|---|---|---|---|---|"]
    for name in [n for n in a["rows"] if n in b["rows"]]:
        ra, rb = a["rows"][name]["all"], b["rows"][name]["all"]
        for f in FIGURES:
            va, vb = ra.get(f), rb.get(f)
            if va is None or vb is None or math.isnan(va) or math.isnan(vb):
                continue
            ca, cb = ra.get(f"{f}_ci"), rb.get(f"{f}_ci")
            overlap = "—" if ca is None or cb is None else \
                ("yes" if abs(va - vb) <= ca + cb else "no")
            lines.append(f"| {name} | {f} | {va:.4f} | {vb:.4f} | {vb - va:+.4f} | {overlap} |")
    return "\n".join(lines) + "\n"
