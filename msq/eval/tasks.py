"""The motion-task table: text-to-motion, trajectory control, inpainting and editing of a
trained bundle, scored with the evaluator (`msq.eval.Evaluator`) against held-out data, written
as OUT.json (every figure) and OUT.md (one table per task), `msq evaluate-tasks`.

    cfg = tasks_config(["checkpoint=checkpoints/msq-t2m", "limit=64"])
    result = run(cfg)               # {"sections": {...}, "machine": ..., ...}; files written

Protocol (HumanML3D's where it has one; the table's header repeats what is reduced):
- Held-out windows are resampled to 20 fps and encoded as h3d263; a window's first caption is
  its text. t2m generates at the ground-truth length. "Real" FID is the first half of the
  held-out set against the second (the finite-sample floor); MPJPE of generated to ground truth
  (canonical frames, mm) is a reference figure only: t2m is not reconstruction.
- Control: the window's own pelvis trajectory (its frame, z-up, 20 fps) and caption.
- Inpainting: each mode with the window's caption; error on the kept part as the task reports it.
- Editing: MotionFix retrieval (batches of 32) of edited vs target and vs source motions, and
  of the source itself as the prediction (the "no edit" baseline).
- Figures are mean +- 95% half-width over `runs` generation repeats, or over the `repeats`
  R-precision shuffles where a row has one run (the Real row, `task_runs=1`).
"""

from __future__ import annotations

import json
import shlex
import sys
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from msq.eval import metrics as M
from msq.eval.heldout import HeldOut, load_heldout, load_triplets, subset
from msq.eval.task_rows import cell, over_runs, pad, progress, rep_h3d263
from msq.eval.tasks_config import (
    INPAINT_MODES,
    SECTIONS,
    TasksEvalConfig,
    check_config,
    tasks_config,
)
from msq.eval.tasks_edit import edit_section
from msq.metrics import mpjpe
from msq_hsi.atomic import write_atomic


def real_row(ev, held: HeldOut, repeats: int, seed: int) -> dict[str, dict[str, float]]:
    """The "Real (held-out)" row: R-precision, MM-Dist, Diversity, skating over shuffles; FID of
    the first half against the second."""
    feats, lengths = pad(held.feats)
    row = ev.score_set(feats, lengths, held.texts, repeats=repeats, seed=seed)
    half = len(feats) // 2
    emb = ev.embed_motion(feats, lengths)
    row["fid"] = M.frechet_distance(emb[:half], emb[half:]) if half >= 2 else float("nan")
    return over_runs([row])


def _generate(gen, texts: list[str], frames: list[int], cfg: TasksEvalConfig, seed: int,
              bar) -> list[np.ndarray]:
    from msq.tasks import generate_ids
    from msq.tasks.common import decode_features
    from msq.tasks.foot_fit import fit_feet_batch
    from msq.tasks.token_fit import reads_features

    out: list[np.ndarray] = []
    for a in range(0, len(texts), cfg.batch):
        ids, fr = generate_ids(gen, texts[a:a + cfg.batch], frames[a:a + cfg.batch],
                               **cfg.sampling(seed * 100_003 + a))
        if cfg.t2m_foot_fit_iters and reads_features(gen.tokenizer):
            ids, _ = fit_feet_batch(gen.tokenizer, ids, fr, iters=cfg.t2m_foot_fit_iters)
        out += [f.numpy() for f in decode_features(gen, ids, fr)]
        bar.update(len(fr))
    return out


def t2m_section(gen, ev, held: HeldOut, cfg: TasksEvalConfig) -> dict[str, Any]:
    """Rows "real" and "ours" (+ MultiModality, MPJPE to ground truth), and the length
    estimator's mean absolute error in frames."""
    from msq.tasks.common import text_condition
    from msq.tasks.generate import predict_lengths

    frames = [int(n) for n in held.lengths]
    real_feats, real_lengths = pad(held.feats)
    rep = gen.tokenizer.representation
    gt = [rep.decode(f) for f in held.feats]
    k = min(cfg.mm_texts, len(held.texts))
    bar = progress(cfg.runs * (len(frames) + k * cfg.mm_gens), "t2m", cfg.progress)
    mm_texts = [t for t in held.texts[:k] for _ in range(cfg.mm_gens)]
    mm_frames = [f for f in frames[:k] for _ in range(cfg.mm_gens)]
    runs = []
    for r in range(cfg.runs):
        out = _generate(gen, held.texts, frames, cfg, cfg.seed + r, bar)
        mm_feats, mm_lengths = pad(_generate(gen, mm_texts, mm_frames, cfg, cfg.seed + r + 7919,
                                              bar))
        row = ev.score_set(*pad(out), held.texts, real_feats=real_feats,
                           real_lengths=real_lengths, repeats=cfg.repeats, seed=cfg.seed + r,
                           mm_feats=mm_feats.reshape(k, cfg.mm_gens, *mm_feats.shape[1:]),
                           mm_lengths=mm_lengths.reshape(k, cfg.mm_gens))
        decoded = [rep.decode(f) for f in out]
        row["mpjpe_mm"] = float(np.mean([mpjpe(d, g) for d, g in zip(decoded, gt, strict=True)]))
        row |= cleanup_figures(decoded, gen.tokenizer.fps)
        runs.append(row)
    bar.close()
    length_err = None
    if gen.length is not None:
        pred = predict_lengths(gen, text_condition(gen, held.texts)[1])
        length_err = float(np.mean(np.abs(np.array(pred) - np.array(frames))))
    real = real_row(ev, held, cfg.repeats, cfg.seed)
    real.update({k: cell(v, None) for k, v in cleanup_figures(gt, gen.tokenizer.fps).items()})
    return {"rows": {"real": real, "ours": over_runs(runs)},
            "n": len(frames), "runs": cfg.runs, "length_mae_frames": length_err,
            "foot_fit_iters": cfg.t2m_foot_fit_iters}


def cleanup_figures(joints: list[np.ndarray], fps: float) -> dict[str, float]:
    """Foot skating ratio of motions `(T_i, 22, 3)` measured on the joints as they are
    (`skating_joints`) and after the foot contact cleanup (`msq.foot_cleanup`,
    configs/cleanup/feet.yaml), the mean joint change it cost (mm), and the share of frames
    with both feet off the ground before and after (`msq.metrics.airborne`). Both ratios read the
    same joints in the same frame; the table's "Foot skating" column reads the motions
    re-encoded as h3d263, which puts the lowest foot on the floor first, so it differs."""
    from msq.foot_cleanup import clean_feet, cleanup_config

    cfg = cleanup_config()
    reports = [clean_feet(j, fps, config=cfg)[1] for j in joints]
    figures = {"skating_joints": [r.skating_before["ratio"] for r in reports],
               "skating_cleaned": [r.skating_after["ratio"] for r in reports],
               "cleanup_change_mm": [r.mean_change_mm for r in reports],
               "airborne_joints": [r.airborne[0] for r in reports],
               "airborne_cleaned": [r.airborne[1] for r in reports]}
    return {k: float(np.mean(v)) for k, v in figures.items()}


def _score_outputs(ev, joints: list[np.ndarray], texts: list[str], held: HeldOut,
                   cfg: TasksEvalConfig, seed: int) -> dict[str, float]:
    """R-precision, FID (vs all held-out windows) and skating of task outputs `(T_i, 22, 3)`."""
    rep = rep_h3d263(ev.model.config.fps)
    feats, lengths = pad([rep.encode(j).astype(np.float32) for j in joints])
    real_feats, real_lengths = pad(held.feats)
    row = ev.score_set(feats, lengths, texts, real_feats=real_feats, real_lengths=real_lengths,
                       repeats=cfg.repeats, seed=seed)
    return row | cleanup_figures(joints, ev.model.config.fps)


def control_section(gen, ev, held: HeldOut, cfg: TasksEvalConfig) -> dict[str, Any]:
    from msq.tasks import control

    n = len(held.texts)
    bar, runs = progress(cfg.task_runs * n, "control", cfg.progress), []
    for r in range(cfg.task_runs):
        joints, errs, generated, by_tokens, fitted = [], [], [], [], []
        for i in range(n):
            motion, err = control(gen, held.joints[i][:, 0], held.texts[i],
                                  heading=cfg.control_heading, root=cfg.control_root,
                                  pelvis_tokens=cfg.control_pelvis_tokens,
                                  fit_iters=cfg.control_fit_iters,
                                  foot_fit_iters=cfg.control_foot_fit_iters,
                                  **cfg.sampling((cfg.seed + r) * 100_003 + i))
            joints.append(motion.joints)
            errs.append(err)
            generated.append(motion.meta["generated_pelvis_error_cm"])
            by_tokens.append(motion.meta["tokens_pelvis_error_cm"])
            fitted.append(motion.meta.get("pelvis_fit_cm", [np.nan, np.nan]))
            bar.update()
        row = _score_outputs(ev, joints, held.texts, held, cfg, cfg.seed + r)
        row["pelvis_error_cm"] = float(np.mean(errs))
        row["generated_pelvis_error_cm"] = float(np.mean(generated))
        row["tokens_pelvis_error_cm"] = float(np.mean(by_tokens))
        row["pelvis_encoded_cm"], row["pelvis_fitted_cm"] = (float(v) for v in
                                                             np.mean(fitted, axis=0))
        runs.append(row)
    bar.close()
    return {"rows": {"ours": over_runs(runs)}, "n": n, "runs": cfg.task_runs,
            "heading": cfg.control_heading, "root": cfg.control_root,
            "pelvis_tokens": cfg.control_pelvis_tokens, "fit_iters": cfg.control_fit_iters,
            "foot_fit_iters": cfg.control_foot_fit_iters}


def inpaint_section(gen, ev, held: HeldOut, cfg: TasksEvalConfig) -> dict[str, Any]:
    """One row per mode; a window whose mask keeps no token (or every token) is skipped and
    counted in `skipped`."""
    from msq.motion import Motion
    from msq.tasks import TaskError, inpaint

    n = len(held.texts)
    bar = progress(cfg.task_runs * n * len(INPAINT_MODES), "inpaint", cfg.progress)
    rows, skipped = {}, {}
    for mode in INPAINT_MODES:
        runs = []
        for r in range(cfg.task_runs):
            joints, texts, errs, seams, skip = [], [], [], [], 0
            kept: dict[str, list[float]] = {k: [] for k in ("tokens", "sampled", "tokenizer")}
            for i in range(n):
                src = Motion(held.joints[i], gen.tokenizer.fps, text=held.texts[i])
                try:
                    motion, err = inpaint(gen, src, mode, text=held.texts[i],
                                          fit_iters=cfg.inpaint_fit_iters,
                                          fit_reg=cfg.inpaint_fit_reg,
                                          fit_feet=cfg.inpaint_fit_feet,
                                          **cfg.sampling((cfg.seed + r) * 100_003 + i))
                except TaskError:
                    skip += 1
                else:
                    joints.append(motion.joints)
                    texts.append(held.texts[i])
                    errs.append(err)
                    for k, values in kept.items():
                        values.append(motion.meta[f"{k}_kept_error_mm"])
                    seams.append(motion.meta["seam_step_mm"] or float("nan"))
                bar.update()
            if len(joints) < 2:
                raise ValueError(f"inpaint mode={mode}: {len(joints)} of {n} windows could be "
                                 "inpainted; the table needs at least 2")
            row = _score_outputs(ev, joints, texts, held, cfg, cfg.seed + r)
            row["kept_error_mm"] = float(np.mean(errs))
            for k, values in kept.items():
                row[f"{k}_kept_error_mm"] = float(np.mean(values))
            row["seam_step_mm"] = float(np.mean(seams)) if mode in ("prefix", "suffix",
                                                                   "inbetween") else float("nan")
            runs.append(row)
        rows[mode], skipped[mode] = over_runs(runs), skip
    bar.close()
    return {"rows": rows, "n": n, "runs": cfg.task_runs, "skipped": skipped,
            "fit_iters": cfg.inpaint_fit_iters, "fit_reg": cfg.inpaint_fit_reg,
            "fit_feet": cfg.inpaint_fit_feet}


# -- the run ----------------------------------------------------------------------------------

def _stamp(folder: str | None) -> list[float] | None:
    """(bytes, newest mtime) of a checkpoint folder's weights and configs: a retrained
    checkpoint under the same path is not mistaken for the one a stored section was computed
    with, while editing its CARD.md or curves does not throw the figures away."""
    if folder is None or not Path(folder).is_dir():
        return None
    files = [f.stat() for f in Path(folder).rglob("*")
             if f.is_file() and f.suffix in (".safetensors", ".json")]
    return [float(sum(f.st_size for f in files)), max((f.st_mtime for f in files), default=0.0)]


def section_settings(cfg: TasksEvalConfig, name: str) -> dict[str, Any]:
    """The settings a section's figures depend on: a stored section is reused only when these
    are unchanged."""
    common = dict(evaluator=cfg.evaluator, evaluator_stamp=_stamp(cfg.evaluator),
                  repeats=cfg.repeats, seed=cfg.seed, temperature=cfg.temperature,
                  precision=cfg.precision)
    if name == "edit":
        return dict(common, edit_checkpoint=cfg.edit_checkpoint,
                    edit_stamp=_stamp(cfg.edit_checkpoint), edits_heldout=cfg.edits_heldout,
                    edit_limit=cfg.edit_limit, edit_steps=cfg.edit_steps, edit_cfg=cfg.edit_cfg,
                    edit_remask=cfg.edit_remask, edit_residual=cfg.edit_residual,
                    task_runs=cfg.task_runs)
    common.update(checkpoint=cfg.checkpoint, checkpoint_stamp=_stamp(cfg.checkpoint),
                  heldout=cfg.heldout, limit=cfg.limit,
                  steps=cfg.steps, cfg_scale=cfg.cfg_scale)
    if name == "t2m":
        return dict(common, runs=cfg.runs, mm_texts=cfg.mm_texts, mm_gens=cfg.mm_gens,
                    t2m_foot_fit_iters=cfg.t2m_foot_fit_iters)
    if name == "control":
        common.update(control_heading=cfg.control_heading, control_root=cfg.control_root,
                      control_pelvis_tokens=cfg.control_pelvis_tokens,
                      control_fit_iters=cfg.control_fit_iters,
                      control_foot_fit_iters=cfg.control_foot_fit_iters)
    if name == "inpaint":
        common.update(inpaint_fit_iters=cfg.inpaint_fit_iters,
                      inpaint_fit_reg=cfg.inpaint_fit_reg,
                      inpaint_fit_feet=cfg.inpaint_fit_feet)
    return dict(common, task_limit=cfg.task_limit, task_runs=cfg.task_runs)


def run(cfg: TasksEvalConfig, command: str | None = None) -> dict[str, Any]:
    """Compute the missing (or, with `force`, all) sections of `cfg.sections`; OUT.json and
    OUT.md are rewritten after each section. Returns the JSON payload."""
    import torch

    from msq.eval.evaluator import Evaluator
    from msq.eval.tasks_report import machine_info, path_size, render_markdown
    from msq.tasks.common import max_frames
    from msq.transformer_io import load_generator

    check_config(cfg)
    if cfg.threads > 0:
        torch.set_num_threads(cfg.threads)
    json_path, md_path = Path(f"{cfg.out}.json"), Path(f"{cfg.out}.md")
    old: dict[str, Any] = {}
    if json_path.is_file():
        try:
            old = json.loads(json_path.read_text()).get("sections", {})
        except (OSError, json.JSONDecodeError, AttributeError):
            old = {}  # an unreadable earlier result is recomputed, not trusted
    payload: dict[str, Any] = {
        "command": command or "msq evaluate-tasks " + shlex.join(sys.argv[1:]),
        "config": asdict(cfg), "machine": machine_info(),
        "checkpoints": {k: {"path": p, "bytes": path_size(p)} for k, p in
                        (("checkpoint", cfg.checkpoint), ("edit_checkpoint", cfg.edit_checkpoint),
                         ("evaluator", cfg.evaluator)) if p is not None},
        # sections not asked for this time stay in the table as they were
        "sections": {n: dict(old[n], reused=True) for n in SECTIONS
                     if n not in cfg.sections and isinstance(old.get(n), dict)}}
    gen = ev = held = None
    for name in cfg.sections:
        settings = section_settings(cfg, name)
        prev = old.get(name)
        if not cfg.force and isinstance(prev, dict) and prev.get("settings") == settings:
            payload["sections"][name] = dict(prev, reused=True)
            continue
        start = time.perf_counter()
        ev = ev or Evaluator.from_pretrained(cfg.evaluator)
        if name == "edit":
            gen_edit = None
            if cfg.edit_checkpoint is not None:
                from msq.tasks.edit import check_edit_bundle

                gen_edit = load_generator(cfg.edit_checkpoint)
                check_edit_bundle(gen_edit)
            part = edit_section(gen_edit, ev, cfg)
        else:
            gen = gen or load_generator(cfg.checkpoint)
            held = held or load_heldout(cfg.heldout, cfg.limit, max_frames(gen),
                                        gen.tokenizer.fps)
            task_held = subset(held, cfg.task_limit)
            fn = {"t2m": t2m_section, "control": control_section,
                  "inpaint": inpaint_section}[name]
            part = fn(gen, ev, held if name == "t2m" else task_held, cfg)
        part.update(settings=settings, wall_s=round(time.perf_counter() - start, 2),
                    reused=False)
        payload["sections"][name] = part
        _write(payload, json_path, md_path, render_markdown)
    _write(payload, json_path, md_path, render_markdown)
    return payload


def _write(payload: dict[str, Any], json_path: Path, md_path: Path, render) -> None:
    secs = payload["sections"]
    payload["sections"] = {n: secs[n] for n in SECTIONS if n in secs}
    write_atomic(json_path, json.dumps(payload, indent=1, allow_nan=True) + "\n")
    write_atomic(md_path, render(payload))


def main(overrides: list[str] | None = None) -> None:
    args = list(sys.argv[1:] if overrides is None else overrides)
    cfg = tasks_config(args)
    payload = run(cfg, "msq evaluate-tasks " + shlex.join(args))
    walls = ", ".join(f"{k} {v['wall_s']:.0f}s" + (" (reused)" if v.get("reused") else "")
                      for k, v in payload["sections"].items() if "wall_s" in v)
    print(f"motion-task table -> {cfg.out}.md, {cfg.out}.json ({walls})")


__all__ = ["HeldOut", "TasksEvalConfig", "check_config", "load_heldout", "load_triplets",
           "main", "real_row", "run", "section_settings", "tasks_config"]
