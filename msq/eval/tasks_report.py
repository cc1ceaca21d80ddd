"""The markdown of the motion-task table (`msq.eval.tasks`) and the machine facts it records."""

from __future__ import annotations

import os
import platform
from pathlib import Path
from typing import Any

NA = "—"


def machine_info() -> dict[str, Any]:
    import torch

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "torch": torch.__version__,
            "torch_threads": torch.get_num_threads(), "python": platform.python_version(),
            "platform": platform.platform()}


def path_size(path: str | None) -> int | None:
    """Bytes of a file or of every file under a folder; None when absent."""
    if path is None or not Path(path).exists():
        return None
    p = Path(path)
    return p.stat().st_size if p.is_file() else sum(f.stat().st_size for f in p.rglob("*")
                                                    if f.is_file())


def fmt(cell: dict[str, float | None] | None, digits: int = 3) -> str:
    """`mean ± ci`; the mean alone for a single figure (ci None); a dash when absent or NaN."""
    mean = None if not cell else cell.get("mean")
    if mean is None or mean != mean:
        return NA
    ci = cell.get("ci")  # type: ignore[union-attr]
    return f"{mean:.{digits}f}" + ("" if ci is None else f" ± {ci:.{digits}f}")


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header),
            *("| " + " | ".join(r) + " |" for r in rows), ""]


R_KEYS = (("top1", 3), ("top2", 3), ("top3", 3))
# the foot contact cleanup (msq.foot_cleanup) on the same outputs: skating after, pose cost
CLEAN_KEYS = (("skating_joints", 3), ("skating_cleaned", 3), ("cleanup_change_mm", 1),
              ("airborne_joints", 3), ("airborne_cleaned", 3))
CLEAN_HEAD = ("Skating, joints ↓", "After cleanup ↓", "Cleanup change (mm)", "Airborne",
              "Airborne, cleaned")
CLEAN_NOTE = (" Skating, joints: the ratio on the output joints as they are; after cleanup: "
              "the same joints after msq.foot_cleanup (configs/cleanup/feet.yaml); cleanup "
              "change: the mean joint displacement it cost; airborne: the share of frames with "
              "no foot joint within 5 cm of the floor, before and after (the cleanup lifts "
              "dragged swing feet, never both). \"Foot skating\" reads the "
              "outputs re-encoded as h3d263 (lowest foot put on the floor), as before.")


def _t2m(sec: dict[str, Any]) -> list[str]:
    cols = [*R_KEYS, ("fid", 3), ("mm_dist", 3), ("diversity", 3), ("multimodality", 3),
            ("foot_skating", 3), *CLEAN_KEYS, ("mpjpe_mm", 1)]
    rows = [[label] + [fmt(sec["rows"][key].get(k), d) for k, d in cols]
            for key, label in (("real", "Real (held-out)"), ("ours", "MSQ t2m (ours)"))]
    lines = _table(["Method", "R@1 ↑", "R@2 ↑", "R@3 ↑", "FID ↓", "MM-Dist ↓", "Diversity →",
                    "MModality ↑", "Foot skating ↓", *CLEAN_HEAD, "MPJPE to GT (mm, ref.)"],
                   rows)
    mae = sec.get("length_mae_frames")
    lines.append(f"{sec['n']} held-out windows, generated at the ground-truth length, "
                 f"{sec['runs']} run(s), {sec.get('foot_fit_iters', 0)} foot-fit steps "
                 "(msq.tasks.foot_fit; 0 = the tokens as sampled). Length estimator: mean "
                 "absolute error "
                 + (f"{mae:.1f} frames at 20 fps." if mae is not None else "n/a (no estimator).")
                 + " Real FID: first half of the held-out set vs the second (finite-sample "
                   "floor). MPJPE is a reference figure: t2m is not reconstruction."
                 + CLEAN_NOTE)
    return lines


def _control(sec: dict[str, Any]) -> list[str]:
    row = sec["rows"]["ours"]
    cols = [("pelvis_error_cm", 1), ("tokens_pelvis_error_cm", 1),
            ("generated_pelvis_error_cm", 1), ("pelvis_encoded_cm", 1), ("pelvis_fitted_cm", 1),
            *R_KEYS, ("fid", 3), ("foot_skating", 3), *CLEAN_KEYS]
    lines = _table(["Method", "Pelvis error (cm) ↓", "Tokens alone (cm) ↓",
                    "All scales' root (cm)", "Path tokens, encoded (cm)",
                    "Path tokens, fitted (cm)", "R@1 ↑", "R@2 ↑", "R@3 ↑", "FID ↓",
                    "Foot skating ↓", *CLEAN_HEAD],
                   [["MSQ control (ours)"] + [fmt(row.get(k), d) for k, d in cols]])
    lines.append(f"{sec['n']} held-out windows, each with its own pelvis trajectory and "
                 f"caption, {sec['runs']} run(s), heading={sec.get('heading', 'travel')}, "
                 f"root={sec.get('root', 'trajectory')}, "
                 f"pelvis_tokens={sec.get('pelvis_tokens', 'encode')} "
                 f"({sec.get('fit_iters', 0)} fitting steps), "
                 f"{sec.get('foot_fit_iters', 0)} foot-fit steps (msq.tasks.foot_fit: every "
                 "generated scale fitted to the path and planted feet). Pelvis error: the "
                 "output's (with "
                 "root=trajectory the asked heading and ground path are written back, so what "
                 "is left is the generated pelvis height; with root=tokens it is the tokens "
                 "alone); tokens alone: the root the fixed pelvis-scale tokens decode to "
                 "(MSQ(1, 1)'s yaw and ground velocity) under the pose all the generated scales "
                 "decode to, no write-back; all scales' root: the root the decoder gives when "
                 "it reads every scale (scales 2-6 move it); path tokens: the MSQ(1, 1) path "
                 "error of the trajectory's own encoding and of the fitted ids "
                 "(msq.tasks.token_fit), nan when not fitted." + CLEAN_NOTE)
    return lines


def _inpaint(sec: dict[str, Any]) -> list[str]:
    cols = [("kept_error_mm", 1), ("tokens_kept_error_mm", 1), ("sampled_kept_error_mm", 1),
            ("tokenizer_kept_error_mm", 1), ("seam_step_mm", 1), *R_KEYS,
            ("fid", 3), ("foot_skating", 3), *CLEAN_KEYS]
    rows = []
    for mode, row in sec["rows"].items():
        cells = [fmt(row.get(k), d) for k, d in cols]
        tokens, own = ((row.get(k) or {}).get("mean") for k in ("tokens_kept_error_mm",
                                                                 "tokenizer_kept_error_mm"))
        ratio = f"{tokens / own:.2f}" if tokens is not None and own else NA
        rows.append([mode] + cells[:4] + [ratio] + cells[4:] + [str(sec["skipped"][mode])])
    lines = _table(["Mode", "Kept-part error (mm) ↓", "Tokens alone (mm) ↓", "Sampled (mm)",
                    "Tokenizer's own (mm)", "Tokens / tokenizer ↓", "Seam step (mm)",
                    "R@1 ↑", "R@2 ↑", "R@3 ↑", "FID ↓",
                    "Foot skating ↓", *CLEAN_HEAD, "Skipped"], rows)
    lines.append(f"{sec['n']} held-out windows with their captions, {sec['runs']} run(s); "
                 "kept-part error as msq.tasks.inpaint reports it (root-relative): the output "
                 "keeps the given part as given (msq.tasks.inpaint_keep); tokens alone: the "
                 "decoded tokens' own kept-part error before that, after fitting them to the "
                 f"kept part (msq.tasks.token_fit, {sec.get('fit_iters', 0)} steps, "
                 f"fit_reg={sec.get('fit_reg', 0)}, fit_feet={sec.get('fit_feet', False)}); "
                 "sampled: the same for the ids as sampled; "
                 "tokenizer's own: the kept-part error of the source's own tokens decoded (the "
                 "issue's bar is 1.5x it); seam step: the mean over windows of the largest mean "
                 "joint step across a seam (mm per frame)." + CLEAN_NOTE)
    return lines


def _edit(sec: dict[str, Any]) -> list[str]:
    header = ["Method"] + [f"{g} {m}" for g in ("g2t", "g2s")
                           for m in ("R@1 ↑", "R@2 ↑", "R@3 ↑", "AvgR ↓")]
    keys = [f"{g}_{m}" for g in ("g2t", "g2s") for m in ("R@1", "R@2", "R@3", "AvgR")]
    if sec.get("not_run"):
        return _table(header, [[label] + [f"not run ({sec['not_run']})"] + [NA] * 7
                               for label in ("MSQ edit (ours)", "Source as prediction")])
    labels = (("ours", "MSQ edit (ours)"), ("roundtrip", "Source through the tokenizer"),
              ("source", "Source as prediction"))
    rows = [[label] + [fmt(sec["rows"][key].get(k), 3) for k in keys]
            for key, label in labels if key in sec["rows"]]
    lines = _table(header, rows)
    lines.append(f"{sec['n']} held-out triplets, batches of 32, {sec['runs']} run(s), "
                 f"remask={sec.get('remask', 1.0)}, residual={sec.get('residual', False)}; "
                 "g2t: edited vs target, g2s: edited vs source (cosine). Source through the "
                 "tokenizer: the source encoded and decoded by the edit bundle's tokenizer, "
                 "no edit: the best any output of its tokens can keep of the source.")
    return lines


TITLES = {"t2m": ("Text-to-motion", _t2m), "control": ("Trajectory control", _control),
          "inpaint": ("Inpainting", _inpaint), "edit": ("Editing (MotionFix retrieval)", _edit)}


def render_markdown(payload: dict[str, Any]) -> str:
    cfg, mach = payload["config"], payload["machine"]
    lines = ["# MSQ motion-task table", "", f"Command: `{payload['command']}`", "",
             f"Machine: {mach['cpu']}, {mach['cores']} cores, torch {mach['torch']} "
             f"({mach['torch_threads']} threads).", ""]
    for key, c in payload["checkpoints"].items():
        size = f"{c['bytes'] / 1e6:.1f} MB" if c["bytes"] is not None else "absent"
        lines.append(f"- {key}: `{c['path']}` ({size})")
    lines += ["", f"Protocol: K={cfg['steps']} iterations, cfg scale {cfg['cfg_scale']}, "
              f"temperature {cfg['temperature']}; R-precision over {cfg['repeats']} shuffles in "
              f"batches of 32; t2m over {cfg['runs']} generation run(s), control / inpainting / "
              f"editing over {cfg['task_runs']} (with one run the ± is over the shuffles); "
              f"MultiModality on {cfg['mm_texts']} texts x {cfg['mm_gens']} generations "
              "(HumanML3D: 10 pairs of 20). Embedding distances are the evaluator's "
              "(L2-normalised), not comparable with published HumanML3D figures. Figures: "
              "mean ± 95% half-width.", "",
             "Defaults (configs/eval/tasks.yaml) are sized for about 15 minutes on 1 CPU "
             "thread and are below the HumanML3D protocol where this run's settings say so: "
             f"t2m windows limit={cfg['limit']} (null = all), control / inpainting "
             f"task_limit={cfg['task_limit']}, generation runs={cfg['runs']} (HumanML3D "
             f"repeats 20 times), task_runs={cfg['task_runs']}, mm_gens={cfg['mm_gens']} "
             "(HumanML3D: 20).", ""]
    for name, sec in payload["sections"].items():
        title, render = TITLES[name]
        wall = f" ({sec['wall_s']:.0f} s" + (", reused" if sec.get("reused") else "") + ")"
        lines += [f"## {title}{wall}", "", *render(sec), ""]
    return "\n".join(lines).rstrip() + "\n"
