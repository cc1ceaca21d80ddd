"""How much of an edit source a tokenizer keeps: the MotionFix retrieval of the held-out edit
sources passed through a bundle's tokenizer (encode, decode, no edit), against the targets
(g2t) and the sources (g2s). No editor decoded from those tokens can do better than this
without `residual=true` (README, "Editing").

    python tools/edit_roundtrip.py --checkpoint checkpoints/msq-t2m checkpoints/msq-edit
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--checkpoint", nargs="+", default=["checkpoints/msq-edit"],
                    help="generator bundles whose tokenizer copy is measured")
    ap.add_argument("--heldout", default="outputs/edits/heldout")
    ap.add_argument("--evaluator", default="checkpoints/msq-eval")
    args = ap.parse_args(argv)
    for flag, path in (("--heldout", args.heldout), ("--evaluator", args.evaluator),
                       *(("--checkpoint", c) for c in args.checkpoint)):
        if not Path(path).is_dir():
            ap.error(f"{flag} {path}: not a folder")

    from msq.eval.evaluator import Evaluator
    from msq.eval.heldout import load_triplets
    from msq.eval.tasks import _pad, _rep, _retrieval
    from msq.tasks.common import decode_features, encode_ids, max_frames
    from msq.transformer_io import load_generator

    ev = Evaluator.from_pretrained(args.evaluator)
    rep = _rep(ev.model.config.fps)

    def embed(joints):
        return ev.embed_motion(*_pad([rep.encode(j).astype(np.float32) for j in joints]))

    print("| tokenizer of | g2t R@1 | g2s R@1 |\n|---|---|---|")
    for ck in args.checkpoint:
        gen = load_generator(ck)
        src, tgt, _ = load_triplets(args.heldout, None, max_frames(gen), gen.tokenizer.fps)
        own = gen.tokenizer.representation
        trip = []
        for s in src:
            f = own.encode(s)
            trip.append(own.decode(decode_features(gen, encode_ids(gen, f), [len(f)])[0]
                                   .numpy()))
        src_emb = embed(src)
        res = _retrieval(embed(trip), embed(tgt), src_emb, 20, 0)
        print(f"| {ck} | {res['g2t_R@1']:.3f} | {res['g2s_R@1']:.3f} |")
    base = _retrieval(src_emb, embed(tgt), src_emb, 20, 0)
    print(f"| the source itself | {base['g2t_R@1']:.3f} | {base['g2s_R@1']:.3f} |")


if __name__ == "__main__":
    main()
