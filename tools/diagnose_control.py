"""Where trajectory control loses the path: the pelvis error with nothing written back, at
each place issue 18 names, on held-out windows with their own pelvis paths and captions.

    python tools/diagnose_control.py --checkpoint checkpoints/msq-t2m --every 15

Rows (mean pelvis error over frames, cm; ground-truth rows in the representation's canonical
frame, control rows in the asked frame, as `msq.tasks.control` measures them):
- what the tokens can carry: the tokenizer's reconstruction of the real motion (all its
  tokens), and of the trajectory features control builds (the path on the mean pose);
- how the path becomes fixed tokens: control with heading travel / none / the real facing (the
  encoder's pelvis ids), and with the pelvis ids fitted to the path (`msq.tasks.token_fit`):
  their root when all scales are decoded, and the root the pelvis scale itself decodes to
  (`root=tokens`, what control reports as the tokens alone), and with the foot fit on top
  (`msq.tasks.foot_fit`, the default; every other row keeps the sampled tokens,
  `foot_fit_iters=0`);
- what the transformer does with fixed tokens: the real motion's scale-1 (and scale 1-2) tokens
  fixed, the rest generated;
- the sampler: best of 8 draws by the tokens' own error, 3 redraw rounds of the frames more
  than 10 cm off, and a second pass whose scale-1 tokens are the tokenizer's encoding of the
  first pass's output with the asked ground path written back.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--checkpoint", default="checkpoints/msq-t2m")
    ap.add_argument("--heldout", default="outputs/captions/heldout")
    ap.add_argument("--every", type=int, default=15, help="every n-th held-out window")
    ap.add_argument("--cfg", type=float, default=4.0)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args(argv)
    if args.every < 1:
        ap.error(f"--every {args.every}: expected at least 1")
    for flag, path in (("--heldout", args.heldout), ("--checkpoint", args.checkpoint)):
        if not Path(path).is_dir():
            ap.error(f"{flag} {path}: not a folder")

    import torch

    from msq.eval.heldout import load_heldout
    from msq.eval.tasks_report import machine_info
    from msq.metrics import facing
    from msq.rotation import rotate_z
    from msq.sampling import sample
    from msq.tasks.common import (
        decode_features,
        encode_ids,
        max_frames,
        text_condition,
        token_counts,
    )
    from msq.tasks.control import canonical_transform, control_batch, trajectory_features
    from msq.transformer_io import load_generator

    torch.set_num_threads(args.threads)
    gen = load_generator(args.checkpoint)
    rep = gen.tokenizer.representation
    held = load_heldout(args.heldout, None, max_frames(gen), gen.tokenizer.fps)
    rows: dict[str, list[float]] = {}
    start = time.perf_counter()

    def add(key: str, value: float) -> None:
        rows.setdefault(key, []).append(float(value))

    def path_error(ids, frames: int, ref: np.ndarray) -> float:
        out = rep.decode(decode_features(gen, [i.cpu() for i in ids], [frames])[0].numpy())
        return float(np.linalg.norm(out[:, 0, :2] - ref[:, 0, :2], axis=1).mean() * 100)

    for i in range(0, len(held.texts), args.every):
        joints, text = held.joints[i], held.texts[i]
        feats = rep.encode(joints)
        frames, ref = len(feats), rep.decode(feats)
        real_ids = encode_ids(gen, feats)
        add("tokenizer: the real motion's tokens", path_error(real_ids, frames, ref))
        traj = ref[:, 0]
        origin, yaw = canonical_transform(traj, "travel")
        tf = trajectory_features(rotate_z(traj - origin, yaw),
                                 gen.tokenizer.feature_mean.cpu().numpy(), frames)
        path_ids = encode_ids(gen, tf)
        moved = rep.decode(decode_features(gen, path_ids, [frames])[0].numpy())
        moved = rotate_z(moved, -yaw) + origin
        add("tokenizer: the trajectory features' tokens (path on the mean pose)",
            np.linalg.norm(moved[:, 0, :2] - traj[:, :2], axis=1).mean() * 100)
        for label, heading in (("travel", "travel"), ("none", "none"),
                               ("the real facing", np.unwrap(facing(ref)))):
            m = control_batch(gen, traj, text, seed=i, root="generated", cfg_scale=args.cfg,
                              heading=heading, pelvis_tokens="encode", foot_fit_iters=0)[0]
            add(f"control, heading {label}", m.meta["generated_pelvis_error_cm"])
        m = control_batch(gen, traj, text, seed=i, root="generated", cfg_scale=args.cfg,
                          foot_fit_iters=0)[0]
        add("control travel, fitted pelvis tokens: the root all scales decode to",
            m.meta["generated_pelvis_error_cm"])
        add("control travel, fitted pelvis tokens: the root the pelvis scale decodes to "
            "(root=tokens)", m.meta["tokens_pelvis_error_cm"])
        fitted = control_batch(gen, traj, text, seed=i, root="generated", cfg_scale=args.cfg)[0]
        add("control travel, fitted pelvis tokens + the foot fit (the default): the root all "
            "scales decode to", fitted.meta["generated_pelvis_error_cm"])
        cond = text_condition(gen, [text])[0]
        counts = token_counts(gen, [frames])
        for n in (1, 2):
            mask = [torch.zeros_like(x, dtype=torch.bool) for x in real_ids]
            for s in range(n):
                mask[s] = real_ids[s] >= 0
            ids = sample(gen.transformer, cond, counts, 5, cfg_scale=args.cfg, seed=i,
                         fixed_ids=real_ids, fixed_mask=mask)
            add(f"real scale{'s 1-2' if n == 2 else ' 1'} tokens fixed, the rest generated",
                path_error(ids, frames, ref))
        best = control_batch(gen, traj, text, num=8, seed=i, root="generated",
                             cfg_scale=args.cfg, pelvis_tokens="encode", foot_fit_iters=0)
        add("control travel, best of 8 draws", min(m.meta["generated_pelvis_error_cm"]
                                                   for m in best))

        def off_path(motions, round_, traj=traj):
            return [np.linalg.norm(m.joints[:, 0] - traj, axis=1) > 0.10 for m in motions]

        m = control_batch(gen, traj, text, seed=i, root="generated", cfg_scale=args.cfg,
                          redraw_frames=off_path, redraw_rounds=3, pelvis_tokens="encode",
                          foot_fit_iters=0)[0]
        add("control travel, 3 redraw rounds of frames > 10 cm off",
            m.meta["generated_pelvis_error_cm"])
        # two passes: the first output with the asked ground path written back, re-encoded;
        # its scale-1 tokens fixed (a path the tokenizer itself wrote), the rest drawn again
        first = control_batch(gen, traj, text, seed=i, root="generated", cfg_scale=args.cfg,
                              pelvis_tokens="encode", foot_fit_iters=0)[0]
        back = decode_features(gen, [torch.as_tensor(x)[None] for x in first.meta["ids"]],
                               [frames])[0].numpy()
        back[:, list(rep.integrated_channels)] = tf[:, list(rep.integrated_channels)]
        again = encode_ids(gen, back)
        mask = [torch.zeros_like(x, dtype=torch.bool) for x in again]
        mask[0] = again[0] >= 0
        ids = sample(gen.transformer, cond, counts, 5, cfg_scale=args.cfg, seed=i + 1,
                     fixed_ids=again, fixed_mask=mask)
        second = rep.decode(decode_features(gen, [x.cpu() for x in ids], [frames])[0].numpy())
        second = rotate_z(second, -yaw) + origin
        add("control travel, then scale 1 of its written-back output fixed and the rest redrawn",
            np.linalg.norm(second[:, 0] - traj, axis=1).mean() * 100)  # 3-D, as control reports
    mach = machine_info()
    n = len(next(iter(rows.values())))
    print(f"command: python tools/diagnose_control.py {shlex.join(argv or sys.argv[1:])}")
    print(f"machine: {mach['cpu']}, {mach['cores']} cores, torch {mach['torch']} "
          f"({args.threads} thread(s)); {n} held-out windows; "
          f"{time.perf_counter() - start:.0f} s")
    print("| what | pelvis error, no write-back (cm) |\n|---|---|")
    for key, values in rows.items():
        print(f"| {key} | {np.mean(values):.1f} |")


if __name__ == "__main__":
    main()
