"""The paper's Table A4 on our data: 2-, 4-, 6- and 8-scale tokenizers (configs/scales/N.yaml),
each trained with the same budget (steps, batch, lr schedule, data, seed), then evaluated on the
held-out synthetic windows: MPJPE (global, root-aligned, local) and mean codebook usage.

    python tools/scale_presets_a4.py --out-root outputs/a4 --out-md docs/table_a4.md \
        --steps 1500 --lr 1e-3 --warmup 150 --threads 1

Each preset trains into `<out-root>/scales<N>` through msq.train.train_tokenizer.train (the same
code as `msq train-tokenizer ... tokenizer.scales=N`). Resumable: a preset whose checkpoint already
reached `--steps` is only evaluated, an interrupted one continues from its checkpoint, and a
folder trained with a different budget is refused (delete it or pick another --out-root).
The paper's trend is the check: more scales reconstruct better.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tools"))

from benchlib import command, machine  # noqa: E402

from msq.train import data as D  # noqa: E402
from msq.train.evaluate import windows_tensor  # noqa: E402
from msq.train.metrics import evaluate_reconstruction  # noqa: E402
from msq_hsi.atomic import write_atomic  # noqa: E402

PRESETS = ("2", "4", "6", "8")
# the TrainConfig fields that make up the budget: every preset must share them
BUDGET_KEYS = ("steps", "batch_size", "window", "stride", "lr", "min_lr", "warmup", "seed",
               "data", "heldout", "data_limit", "cmu", "cmu_train", "representation")


class BudgetMismatch(ValueError):
    """An existing preset folder was trained with another budget than the one asked for."""


def budget_overrides(args: argparse.Namespace) -> list[str]:
    """The `msq train-tokenizer` overrides every preset shares (`tokenizer.scales` excluded)."""
    ov = [f"data={args.data}", f"heldout={args.heldout}", f"steps={args.steps}",
          f"batch_size={args.batch_size}", f"lr={args.lr}", f"warmup={args.warmup}",
          f"seed={args.seed}", f"threads={args.threads}", f"representation={args.representation}",
          f"eval_every={args.eval_every}", "progress=false"]
    if args.min_lr is not None:
        ov.append(f"min_lr={args.min_lr}")
    if args.data_limit is not None:
        ov.append(f"data_limit={args.data_limit}")
    if args.no_cmu:
        ov.append("cmu=null")
    return ov + list(args.override)


def preset_overrides(args: argparse.Namespace, preset: str) -> list[str]:
    out = Path(args.out_root) / f"scales{preset}"
    return budget_overrides(args) + [f"out={out}", f"tokenizer.scales={preset}"]


def trained_steps(out: Path) -> int:
    """Steps the checkpoint in `out/ckpt` has reached (0 when there is none)."""
    state = out / "ckpt" / "state.json"
    return int(json.loads(state.read_text())["step"]) if state.is_file() else 0


def check_budget(out: Path, cfg) -> None:
    """Refuse to resume or reuse `out` when its recorded config differs on a budget key."""
    state = out / "ckpt" / "state.json"
    if not state.is_file():
        return
    from dataclasses import asdict

    old = json.loads(state.read_text()).get("config", {})
    new = json.loads(json.dumps(asdict(cfg), default=str))
    diff = {k: (old.get(k), new.get(k)) for k in BUDGET_KEYS if old.get(k) != new.get(k)}
    if old.get("tokenizer", {}).get("scales") != new["tokenizer"]["scales"]:
        diff["tokenizer.scales"] = (old.get("tokenizer", {}).get("scales"),
                                    new["tokenizer"]["scales"])
    if diff:
        raise BudgetMismatch(f"{out}: trained with another budget, (old, new) = {diff}; delete "
                             "the folder or choose another --out-root")


def train_preset(args: argparse.Namespace, preset: str) -> tuple[Path, float]:
    """Train (or resume, or skip) one preset; returns `(final dir, training seconds)`."""
    from msq.train.train_tokenizer import train, train_config

    cfg = train_config(preset_overrides(args, preset))
    out = Path(cfg.out)
    check_budget(out, cfg)
    done = trained_steps(out)
    if done >= cfg.steps and (out / "final" / "config.json").is_file():
        print(f"scales {preset}: {out} already at step {done}; evaluating only", flush=True)
    else:
        print(f"scales {preset}: training {out} from step {done} to {cfg.steps}", flush=True)
        train(cfg)
    state = json.loads((out / "ckpt" / "state.json").read_text())
    return out / "final", float(state.get("elapsed_s", 0.0))


def _rel(path: str | Path) -> str:
    """`path` relative to the repository when it lies inside it (portable tables)."""
    p = Path(path).resolve()
    return str(p.relative_to(REPO)) if p.is_relative_to(REPO) else str(path)


def last_val_recon(out: Path) -> float:
    """The trainer's last held-out recon loss (normalised L1) in `out/metrics.csv`; nan if none."""
    csv = out / "metrics.csv"
    if not csv.is_file():
        return float("nan")
    vals = [line.rsplit(",", 1)[-1] for line in csv.read_text().splitlines()[1:]]
    vals = [v for v in vals if v.strip()]
    return float(vals[-1]) if vals else float("nan")


def evaluate_preset(final: Path, heldout: str, window: int, limit: int | None) -> dict:
    """Held-out figures of one trained preset (msq.train.metrics)."""
    import torch

    from msq.tokenizer import MSQTokenizer

    torch.manual_seed(0)
    model = MSQTokenizer.from_pretrained(final)
    clips = D.load_clips(heldout, model.config.representation, model.fps, model.dim, limit)
    x, n = windows_tensor(clips, window)
    r = evaluate_reconstruction(model, x, n)
    usage = [c["usage"] for c in r["codebook"]]
    return {"scales": model.num_scales, "parameters": model.num_parameters(),
            "tokens": sum(model.preset.token_counts(window)),
            "mpjpe_mm": r["mpjpe_mm"], "mpjpe_root_mm": r["mpjpe_root_mm"],
            "mpjpe_local_mm": r["mpjpe_local_mm"], "usage_mean": sum(usage) / len(usage),
            "usage_min": min(usage), "windows": r["windows"]}


def markdown(rows: list[dict], args: argparse.Namespace) -> str:
    head = ["scales", "tokens / window", "parameters", "MPJPE mm", "root-aligned mm",
            "local mm", "held-out recon L1", "codebook usage mean (min)", "train min (shared CPU)"]
    # repository-relative paths in the text, so the table reads the same in any checkout
    budget = " ".join(budget_overrides(args)).replace(f"{REPO}/", "")
    lines = ["## Table A4: number of scales, same training budget", "",
             f"machine: {machine()}", f"command: {command()}",
             f"budget (every preset): `msq train-tokenizer {budget}`"
             f" + `tokenizer.scales=N out={args.out_root}/scalesN`",
             "held-out recon L1: the trainer's last held-out loss (normalised features, "
             "64-frame windows)",
             f"held-out: {_rel(args.heldout)}, {rows[0]['windows'] if rows else 0} windows of <= "
             f"{args.window} frames; tokens / window counted for {args.window} frames", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        lines.append(f"| {r['scales']} | {r['tokens']} | {r['parameters']} | "
                     f"{r['mpjpe_mm']:.1f} | {r['mpjpe_root_mm']:.1f} | "
                     f"{r['mpjpe_local_mm']:.1f} | {r['val_recon']:.4f} | "
                     f"{100 * r['usage_mean']:.1f}% ({100 * r['usage_min']:.1f}%) | "
                     f"{r['train_s'] / 60:.1f} |")
    return "\n".join(lines) + "\n"


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--presets", nargs="+", default=list(PRESETS), choices=PRESETS)
    ap.add_argument("--out-root", default=str(REPO / "outputs/a4"))
    ap.add_argument("--out-md", default=None, help="markdown table file (written atomically)")
    ap.add_argument("--out-json", default=None, help="the figures as JSON")
    ap.add_argument("--data", default=str(REPO / "outputs/corpus/train"))
    ap.add_argument("--heldout", default=str(REPO / "outputs/corpus/heldout"))
    ap.add_argument("--data-limit", type=int, default=None, help="first N files (smoke runs)")
    ap.add_argument("--representation", default="h3d263")
    ap.add_argument("--steps", type=int, default=1500)
    ap.add_argument("--batch-size", type=int, default=32)
    ap.add_argument("--lr", type=float, default=1e-3)
    ap.add_argument("--min-lr", type=float, default=None, help="default: the trainer's")
    ap.add_argument("--warmup", type=int, default=150)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--eval-every", type=int, default=500, help="trainer's held-out loss")
    ap.add_argument("--window", type=int, default=196, help="evaluation window (frames)")
    ap.add_argument("--eval-limit", type=int, default=None, help="first N held-out files")
    ap.add_argument("--no-cmu", action="store_true", help="train on the synthetic data only")
    ap.add_argument("--override", nargs="*", default=[],
                    help="extra trainer key=value overrides shared by every preset")
    args = ap.parse_args(argv)
    if args.steps <= 0 or args.warmup < 0 or args.warmup >= args.steps:
        ap.error(f"--steps {args.steps} / --warmup {args.warmup}: need 0 <= warmup < steps")
    return args


def main(argv: list[str] | None = None) -> int:
    import torch

    args = parse_args(argv)
    torch.set_num_threads(max(args.threads, 1))
    rows = []
    for preset in args.presets:
        t0 = time.perf_counter()
        try:
            final, train_s = train_preset(args, preset)
        except BudgetMismatch as err:
            print(f"scale_presets_a4: error: {err}", file=sys.stderr)
            return 2
        fig = evaluate_preset(final, args.heldout, args.window, args.eval_limit)
        rows.append({"preset": preset, "train_s": train_s,
                     "val_recon": last_val_recon(final.parent), **fig})
        print(f"scales {preset}: MPJPE {fig['mpjpe_mm']:.1f} mm, root-aligned "
              f"{fig['mpjpe_root_mm']:.1f} mm, local {fig['mpjpe_local_mm']:.1f} mm, codebook "
              f"usage {100 * fig['usage_mean']:.1f}% "
              f"({time.perf_counter() - t0:.0f} s)", flush=True)
    text = markdown(rows, args)
    print("\n" + text)
    if args.out_md:
        write_atomic(args.out_md, text)
    if args.out_json:
        write_atomic(args.out_json, json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
