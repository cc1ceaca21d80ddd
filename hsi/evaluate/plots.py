"""Pictures of an evaluation (matplotlib, Agg; every file atomic):

- `plots/<figure>.png`: one per figure, the rows side by side as bars with their 95 % intervals;
- `plots/per_action.png`: goal distance, contact and non-collision per action, rows side by side;
- `plots/goal_distance_hist.png`: the distribution of goal distances per row;
- `worst.png`: the `worst` cases of the generator with the largest goal distance (then the
  lowest contact), each its last frame rendered in its scene (`hsi.render.renderer`, fast path,
  320x240) with the pelvis trail and the target tinted, captioned with the instruction and the
  figures, so a user sees what fails.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from msq_hsi.atomic import atomic_path


def _save(fig: Any, path: Path) -> None:
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    plt.close(fig)


def figure_plots(tab: dict[str, Any], out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hsi.evaluate.table import FIGURES, LABELS

    written = []
    names = list(tab["rows"])
    for f in FIGURES:
        vals = [tab["rows"][n]["all"].get(f) for n in names]
        if all(v is None or (isinstance(v, float) and math.isnan(v)) for v in vals):
            continue
        cis = [tab["rows"][n]["all"].get(f"{f}_ci") or 0.0 for n in names]
        fig, ax = plt.subplots(figsize=(4, 3))
        ax.bar(names, [0 if v is None or math.isnan(v) else v for v in vals], yerr=cis,
               capsize=4, color=["#888"] + ["C0"] * (len(names) - 1))
        ax.set_title(LABELS[f])
        fig.tight_layout()
        _save(fig, out / "plots" / f"{f}.png")
        written.append(out / "plots" / f"{f}.png")
    acts = sorted({a for e in tab["rows"].values() for a in e if a not in ("all", "runs")})
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.2))
    for ax, f in zip(axes, ("goal_distance", "contact", "non_collision"), strict=True):
        w = 0.8 / max(1, len(names))
        for k, n in enumerate(names):
            ys = [tab["rows"][n].get(a, {}).get(f, np.nan) for a in acts]
            ax.bar(np.arange(len(acts)) + k * w, ys, w, label=n)
        ax.set_xticks(np.arange(len(acts)) + 0.4 - w / 2, acts)
        ax.set_title(LABELS[f])
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    _save(fig, out / "plots" / "per_action.png")
    written.append(out / "plots" / "per_action.png")
    return written


def histogram(records: list[dict[str, Any]], out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3))
    for name in sorted({r["row"] for r in records}):
        g = [r["goal_distance"] for r in records if r["row"] == name and r.get("ok")
             and r.get("goal_distance") is not None and not math.isnan(r["goal_distance"])]
        if g:
            ax.hist(g, bins=30, alpha=0.6, label=f"{name} ({len(g)})")
    ax.set_xlabel("goal distance (m)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = out / "plots" / "goal_distance_hist.png"
    _save(fig, path)
    return path


def worst_sheet(records: list[dict[str, Any]], generator: str, out: Path, dataset: Any,
                count: int = 8) -> Path | None:
    """`worst.png` of the module docstring (None when no case of the generator succeeded)."""
    from PIL import Image, ImageDraw

    from hsi.render.config import render_config
    from hsi.render.overlay import font
    from hsi.render.renderer import render_frames
    from msq.motion import Motion

    ok = [r for r in records if r["row"] == generator and r.get("ok")
          and r.get("sample", 0) == 0 and r["run"] == 0]
    if not ok:
        return None
    ok.sort(key=lambda r: (-(r.get("goal_distance") or 0.0), r.get("contact", 1.0)))
    cells = []
    cfg = render_config(["width=320", "height=240", "fps=2", "caption=false", "timestamp=false"])
    rows = {a.motion_id: i for i, a in enumerate(dataset.annotations)}
    for r in ok[:count]:
        scene = dataset[rows[r["motion_id"]]].scene
        motion = Motion.load(out / "motions" / r["motion"])
        frames = list(render_frames(motion, scene, config=cfg, target=r["target_id"]))
        img = Image.fromarray(frames[-1])
        draw = ImageDraw.Draw(img)
        text = f"{r['text'][:48]}\ngoal {r['goal_distance']:.2f} m, contact {r['contact']:.2f}"
        draw.rectangle([0, 0, 320, 30], fill=(0, 0, 0))
        draw.text((4, 2), text, fill=(255, 255, 255), font=font(11))
        cells.append(np.asarray(img))
    cols = min(4, len(cells))
    rows_n = math.ceil(len(cells) / cols)
    sheet = np.full((rows_n * 240, cols * 320, 3), 255, np.uint8)
    for k, c in enumerate(cells):
        y, x = divmod(k, cols)
        sheet[y * 240:(y + 1) * 240, x * 320:(x + 1) * 320] = c[:240, :320, :3]
    path = out / "worst.png"
    with atomic_path(path) as tmp:
        Image.fromarray(sheet).save(tmp, format="PNG")
    return path
