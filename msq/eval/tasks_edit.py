"""The editing section of the motion-task table (`msq.eval.tasks`): MotionFix retrieval of
edited motions against their targets and sources, with the source as the prediction and the
source through the edit bundle's tokenizer as baselines."""

from __future__ import annotations

from typing import Any

import numpy as np

from msq.eval import metrics as M
from msq.eval.heldout import load_triplets
from msq.eval.task_rows import over_runs, pad, progress, rep_h3d263
from msq.eval.tasks_config import TasksEvalConfig


def _retrieval(gen_emb: np.ndarray, tgt: np.ndarray, src: np.ndarray, repeats: int,
               seed: int) -> dict[str, float]:
    rng = np.random.default_rng(seed)
    bs = min(32, len(gen_emb))
    runs = [M.motionfix_retrieval(gen_emb, tgt, src, batch_size=bs, rng=rng)
            for _ in range(repeats)]
    row: dict[str, float] = {"batch_size": float(bs)}
    for k in runs[0]:
        row[k], row[f"{k}_ci"] = M.confidence_interval([x[k] for x in runs])
    return row


def edit_section(gen_edit, ev, cfg: TasksEvalConfig) -> dict[str, Any]:
    if gen_edit is None:
        return {"rows": {}, "not_run": "no edit checkpoint"}
    from msq.motion import Motion
    from msq.tasks import edit
    from msq.tasks.common import max_frames

    fps = gen_edit.tokenizer.fps
    src, tgt, texts = load_triplets(cfg.edits_heldout, cfg.edit_limit, max_frames(gen_edit), fps)
    rep = rep_h3d263(ev.model.config.fps)

    def embed(joints: list[np.ndarray]) -> np.ndarray:
        return ev.embed_motion(*pad([rep.encode(j).astype(np.float32) for j in joints]))

    src_emb, tgt_emb = embed(src), embed(tgt)
    bar, runs = progress(cfg.task_runs * len(src), "edit", cfg.progress), []
    for r in range(cfg.task_runs):
        out = []
        for i, (s, t) in enumerate(zip(src, texts, strict=True)):
            out.append(edit(gen_edit, Motion(s, fps), t, remask=cfg.edit_remask,
                            residual=cfg.edit_residual,
                            **cfg.sampling((cfg.seed + r) * 100_003 + i, edit=True)).joints)
            bar.update()
        runs.append(_retrieval(embed(out), tgt_emb, src_emb, cfg.repeats, cfg.seed + r))
    bar.close()
    base = _retrieval(src_emb, tgt_emb, src_emb, cfg.repeats, cfg.seed)
    # the source through the edit bundle's tokenizer and nothing else: what any output of the
    # tokens keeps of the source at best
    from msq.tasks.common import decode_features, encode_ids

    trip_rep = gen_edit.tokenizer.representation
    trip = []
    for s in src:
        f = trip_rep.encode(s)
        trip.append(trip_rep.decode(decode_features(gen_edit, encode_ids(gen_edit, f),
                                                    [len(f)])[0].numpy()))
    roundtrip = _retrieval(embed(trip), tgt_emb, src_emb, cfg.repeats, cfg.seed)
    return {"rows": {"ours": over_runs(runs), "roundtrip": over_runs([roundtrip]),
                     "source": over_runs([base])}, "n": len(src), "runs": cfg.task_runs,
            "remask": cfg.edit_remask, "residual": cfg.edit_residual}
