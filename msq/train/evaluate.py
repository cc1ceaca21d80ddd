"""Evaluate a tokenizer checkpoint: `msq reconstruct checkpoint=DIR input=FILE.bvh|.npz` and the
held-out report behind the checkpoint cards (`python -m msq.train.evaluate checkpoint=DIR`).

MPJPE is in mm between the joints decoded from the input features and from their reconstruction
(msq.metrics.mpjpe); for h3d263 both are on the canonical body, starting at the origin.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass, field
from pathlib import Path

import torch

from msq.metrics import mpjpe
from msq.train import data as D
from msq.train.metrics import evaluate_reconstruction
from msq_hsi.atomic import write_atomic
from msq_hsi.paths import data_root


@dataclass
class ReconstructConfig:
    checkpoint: str = "???"      # tokenizer folder (config.json + model.safetensors)
    input: str = "???"           # motion file: .bvh, .npz, HumanML3D .npy (or .amc with asf=)
    out: str | None = None       # reconstruction Motion NPZ; default <input stem>_recon.npz
    fps: float | None = None     # the input's true frame rate when its header is wrong
    asf: str | None = None       # skeleton file for .amc input
    scales: list[int] | None = None  # 0-based subset to decode (None = all)
    render: str | None = None    # side-by-side MP4: original (left), reconstruction (right)


def reconstruct_motion(model, motion, scales: list[int] | None = None):
    """`Motion` -> `(reconstructed Motion at the model's rate, reference Motion, figures)`:
    the reference is what the representation itself reproduces (canonical body for h3d263)."""
    from msq.motion import Motion

    rep = model.representation
    m = motion.resample(model.fps)
    feats = rep.encode(m.joints)
    ids = model.encode(feats)
    rec = model.decode(ids, scales=scales, lengths=[len(feats)]).numpy()
    j_ref, j_rec = rep.decode(feats), rep.decode(rec)
    figs = {"mpjpe_mm": mpjpe(j_rec, j_ref),
            "mpjpe_root_mm": mpjpe(j_rec, j_ref, root_aligned=True),
            "mpjpe_local_mm": mpjpe(j_rec, j_ref, local=True),
            "frames": int(len(feats)), "tokens": [int(len(i)) for i in ids]}
    meta = {"source": str(motion.meta.get("source", "")), "tokenizer": model.source, **figs}
    return (Motion(j_rec, model.fps, text=motion.text, meta=meta),
            Motion(j_ref, model.fps, text=motion.text, meta={"reference": True}), figs)


def reconstruct(overrides: list[str]) -> None:
    from msq.io import read_motion
    from msq.tokenizer import MSQTokenizer

    cfg = _parse(overrides)
    inp = Path(cfg.input)
    fps = cfg.fps if cfg.fps else D.CMU_TRUE_FPS.get(inp.stem) if inp.suffix == ".bvh" else None
    motion = read_motion(inp, fps=fps, asf=cfg.asf)
    model = MSQTokenizer.from_pretrained(cfg.checkpoint)
    if cfg.scales is not None:
        bad = [s for s in cfg.scales if not 0 <= s < model.num_scales]
        if bad or not cfg.scales:
            raise ValueError(f"scales={cfg.scales}: expected 0-based scale indices below "
                             f"{model.num_scales} (the checkpoint's scales)")
    out = Path(cfg.out) if cfg.out else inp.with_name(inp.stem + "_recon.npz")
    rec, ref, figs = reconstruct_motion(model, motion, cfg.scales)
    out = rec.save(out)
    print(f"{inp}: {figs['frames']} frames at {model.fps:g} fps, tokens per scale "
          f"{figs['tokens']}; MPJPE {figs['mpjpe_mm']:.1f} mm global, "
          f"{figs['mpjpe_root_mm']:.1f} mm root-aligned, {figs['mpjpe_local_mm']:.1f} mm local "
          f"-> {out}")
    if cfg.render:
        from msq.render_compare import render_compare

        sub = "" if cfg.scales is None else f", scales {[s + 1 for s in cfg.scales]}"
        render_compare(ref.joints, rec.joints, cfg.render, fps=model.fps,
                       title=f"{inp.name}{sub}")
        print(f"side-by-side video ({figs['frames']} frames) -> {cfg.render}")


def _parse(overrides: list[str]) -> ReconstructConfig:
    """key=value with the dataclass's defaults (the verb has no YAML file); every output is
    checked before anything is loaded or written, so a bad name leaves nothing behind."""
    from msq.config import compose
    from msq_hsi.atomic import check_output

    cfg = compose(None, overrides, ReconstructConfig, name="reconstruct")
    if cfg.fps is not None and not cfg.fps > 0:
        raise ValueError(f"fps={cfg.fps:g}: expected a positive frame rate")
    inp = Path(cfg.input)
    check_output(cfg.out if cfg.out else inp.with_name(inp.stem + "_recon.npz"), "out",
                 (".npz",))
    if cfg.render:
        check_output(cfg.render, "render", (".mp4",))
    return cfg


@dataclass
class EvalConfig:
    checkpoint: str = "???"
    heldout: str = "outputs/corpus/heldout"
    cmu_takes: list[str] = field(default_factory=lambda: ["01_01", "131_01", "131_02", "140_09",
                                                          "74_12", "19_14"])
    window: int = 196             # evaluation windows (the paper's longest HumanML3D clips)
    out: str | None = None        # JSON of the figures


def windows_tensor(clips: list[D.MotionClip], window: int) -> tuple[torch.Tensor, torch.Tensor]:
    ds = D.MotionWindows(clips, window, window)
    return ds.batch(range(len(ds)))


def evaluate_checkpoint(cfg: EvalConfig) -> dict:
    from msq.tokenizer import MSQTokenizer

    torch.manual_seed(0)
    model = MSQTokenizer.from_pretrained(cfg.checkpoint)
    rep, fps = model.config.representation, model.fps
    held = D.load_clips(cfg.heldout, rep, fps, model.dim)
    x, n = windows_tensor(held, cfg.window)
    report: dict = {"checkpoint": cfg.checkpoint, "heldout": cfg.heldout, "window": cfg.window,
                    "synthetic_heldout": evaluate_reconstruction(model, x, n)}
    per_take = {}
    for take in cfg.cmu_takes:
        clips = D.encode_motions(D.load_cmu(data_root() / "cmu", [take]), rep, fps, "cmu")
        x, n = windows_tensor(clips, cfg.window)
        r = evaluate_reconstruction(model, x, n)
        per_take[take] = {k: r[k] for k in ("mpjpe_mm", "mpjpe_root_mm", "mpjpe_local_mm",
                                             "pelvis_mm", "frames")}
    report["cmu"] = per_take
    if cfg.out:
        write_atomic(cfg.out, json.dumps(report, indent=1) + "\n")
    return report


def main(argv: list[str] | None = None) -> None:
    args = list(sys.argv[1:] if argv is None else argv)
    cfg = EvalConfig()
    for o in args:
        k, eq, v = o.partition("=")
        if not eq or not hasattr(cfg, k):
            raise SystemExit(f"evaluate: expected key=value with a key of "
                             f"{sorted(vars(cfg))}, got {o!r}")
        setattr(cfg, k, json.loads(v) if k == "cmu_takes" else int(v) if k == "window" else v)
    rep = evaluate_checkpoint(cfg)
    s = rep["synthetic_heldout"]
    print(f"held-out synthetic ({s['windows']} windows of <= {cfg.window} frames): MPJPE "
          f"{s['mpjpe_mm']:.1f} mm global, {s['mpjpe_root_mm']:.1f} mm root-aligned, "
          f"{s['mpjpe_local_mm']:.1f} mm local; pelvis position {s['pelvis_mm']:.1f} mm")
    for i, c in enumerate(s["codebook"]):
        print(f"  scale {i + 1}: {c['used']}/{c['size']} codes used, perplexity "
              f"{c['perplexity']:.1f}")
    for take, r in rep["cmu"].items():
        print(f"CMU {take}: {r['frames']} frames, MPJPE {r['mpjpe_mm']:.1f} mm global, "
              f"{r['mpjpe_root_mm']:.1f} mm root-aligned, {r['mpjpe_local_mm']:.1f} mm local")


if __name__ == "__main__":
    main()
