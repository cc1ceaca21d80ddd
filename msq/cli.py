"""The `msq` command: `msq VERB key=value ...` (hydra overrides)."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

from msq.config import Command, compose, main_for


@dataclass
class ConvertConfig:
    input: str = "???"
    output: str = "???"
    asf: str | None = None
    rig: str | None = None
    fps: float | None = None
    resample: float | None = None
    text: str | None = None


def _tasks():
    # imported when a generation verb runs, so `msq info` does not load torch
    import msq.tasks.cli

    return msq.tasks.cli


def convert(overrides: list[str]) -> None:
    from msq.io import read_motion, save_bvh

    cfg = compose("convert", overrides, ConvertConfig)
    motion = read_motion(cfg.input, asf=cfg.asf, rig=cfg.rig, fps=cfg.fps)
    if cfg.resample:
        motion = motion.resample(cfg.resample)
    if cfg.text is not None:
        motion = motion.copy(text=cfg.text)
    out = Path(cfg.output)
    if out.suffix.lower() == ".bvh":
        save_bvh(motion, out)
    elif out.suffix.lower() == ".npz":
        motion.save(out)
    else:
        raise ValueError(f"output {out}: expected a .npz or .bvh file name")
    print(f"{cfg.input} -> {out}: {motion}")


def info(overrides: list[str]) -> None:
    from msq.skeleton import standing_height

    if len(overrides) != 1 or not overrides[0].startswith("input="):
        raise ValueError("usage: msq info input=FILE")
    from msq.io import read_motion

    motion = read_motion(overrides[0].split("=", 1)[1])
    print(motion)
    print(f"standing height {standing_height(motion.joints):.3f} m; meta {motion.meta}")


COMMANDS = {
    "convert": Command("BVH/AMC/NPZ -> Motion NPZ or BVH (configs/convert.yaml)", convert),
    "info": Command("print a motion file's frames, rate, height and provenance", info),
    "compose": Command("compose two motions' MSQ tokens: mode=temporal at=F | mode=spatial "
                       "scale=S (a=, b=, checkpoint=, out=) [reharmonise=true generator=DIR "
                       "text= window= width=]",
                       # imported when the verb runs, so `msq info` does not load torch
                       lambda o: __import__("msq.compose", fromlist=["main"]).main(o)),
    "generate": Command("text -> motion: text=\"...\" [length=FRAMES] out=F.npz [video=F.mp4] "
                        "[checkpoint=DIR steps= cfg= temperature= top_k= seed= num=N] "
                        "(configs/generate.yaml)", lambda o: _tasks().generate_main(o)),
    "control": Command("pelvis trajectory control: trajectory=T.npy [text=...] out=F.npz "
                       "(configs/control.yaml); prints the pelvis error in cm",
                       lambda o: _tasks().control_main(o)),
    "inpaint": Command("regenerate part of a motion: source=F mode=prefix|suffix|inbetween|"
                       "upper|lower [keep=0.3] [text=...] out=F.npz (configs/inpaint.yaml)",
                       lambda o: _tasks().inpaint_main(o)),
    "edit": Command("text-based editing: source=F text=\"...\" out=F.npz with an edit bundle "
                    "(configs/edit.yaml)", lambda o: _tasks().edit_main(o)),
    "train-tokenizer": Command("train the MSQ tokenizer: data=DIR out=DIR steps=N "
                               "[representation=h3d263|joints66] (configs/train/tokenizer.yaml)",
                               lambda o: __import__("msq.train.train_tokenizer",
                                                    fromlist=["main"]).main(o)),
    "train-transformer": Command("train the masked transformer: data=DIR out=DIR steps=N "
                                 "[task=t2m|edit] (configs/train/transformer.yaml)",
                                 lambda o: __import__("msq.train.train_transformer",
                                                      fromlist=["main"]).main(o)),
    "evaluate-tasks": Command("the motion-task table (t2m, control, inpainting, editing): "
                              "[checkpoint=DIR edit_checkpoint=DIR|null limit=N out=STEM "
                              "force=true] (configs/eval/tasks.yaml)",
                              lambda o: __import__("msq.eval.tasks", fromlist=["main"]).main(o)),
    "train-evaluator": Command("train the text-motion evaluator: data=DIR heldout=DIR out=DIR "
                               "(configs/eval/evaluator.yaml)",
                               lambda o: __import__("msq.eval.train_evaluator",
                                                    fromlist=["main"]).main(o)),
    "reconstruct": Command("tokenize and decode a motion: checkpoint=DIR input=FILE.bvh|.npz "
                           "[out=FILE.npz] [fps=F] [render=SIDE.mp4]; prints MPJPE",
                           lambda o: __import__("msq.train.evaluate",
                                                fromlist=["reconstruct"]).reconstruct(o)),
}


def main(argv: list[str] | None = None) -> int:
    return main_for("msq", COMMANDS, argv)


if __name__ == "__main__":
    sys.exit(main())
