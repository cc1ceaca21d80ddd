"""Give a stage-2 bundle a decoder-only fine-tune of its tokenizer, refusing any tokenizer that
would change a token: the transformer was trained on the ids the old tokenizer makes, so a
swap is valid only when every probe motion gets exactly the same ids.

    python tools/swap_tokenizer.py --bundle outputs/stage2/ship/final \\
        --tokenizer outputs/stage2/decoder/final --probe outputs/stage2/motions_val \\
        --out checkpoints/msq-hsi

(`msq train-tokenizer init=... finetune=decoder` makes such a tokenizer.) The bundle's
`meta.tokenizer` is rewritten to the new tokenizer (what `generator=scene` checks) and
`meta.tokenizer_swap` records the old one, the probe and its count.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch


def same_ids(old, new, folder: Path, limit: int) -> int:
    """Motions of `folder` whose ids agree under both tokenizers (SystemExit on the first that
    does not)."""
    from msq.motion import Motion

    files = sorted(folder.glob("*.npz"))[:limit]
    for f in files:
        m = Motion.load(f).resample(old.fps)
        feats = torch.from_numpy(old.representation.encode(m.joints))[None]
        a, b = old.encode(feats), new.encode(feats)
        if any(not torch.equal(x, y) for x, y in zip(a, b, strict=True)):
            raise SystemExit(f"{f}: the new tokenizer gives other ids; only a decoder-only "
                             "fine-tune (finetune=decoder) can be swapped in")
    return len(files)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--bundle", required=True)
    ap.add_argument("--tokenizer", required=True)
    ap.add_argument("--probe", required=True, help="a folder of Motion NPZ files")
    ap.add_argument("--limit", type=int, default=400)
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    import affordance.tokens  # noqa: F401  (the scene encoder's module kind)
    from hsi.stage2.train import tokenizer_id
    from msq.tokenizer import MSQTokenizer
    from msq.transformer_io import load_generator, save_generator

    gen = load_generator(args.bundle)
    new = MSQTokenizer.from_pretrained(args.tokenizer)
    n = same_ids(gen.tokenizer, new, Path(args.probe), args.limit)
    gen.meta["tokenizer_swap"] = {"from": gen.meta.get("tokenizer"), "source": args.tokenizer,
                                  "probe": args.probe, "probe_motions": n,
                                  "ids_identical": True}
    gen.tokenizer = new
    gen.meta["tokenizer"] = tokenizer_id(new)
    print(f"{n} probe motions: identical ids; bundle written to "
          f"{save_generator(args.out, gen)}")


if __name__ == "__main__":
    sys.exit(main())
