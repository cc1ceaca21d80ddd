"""The `msq` command: `msq VERB key=value ...` (hydra overrides)."""

from __future__ import annotations

import sys
from dataclasses import dataclass

from msq.config import compose
from msq.verbs import Command, Keys, main_for


@dataclass
class ConvertConfig:
    input: str = "???"           # .bvh, .amc (with asf=), .npz or HumanML3D .npy
    output: str = "???"          # .npz or .bvh
    asf: str | None = None       # skeleton file for .amc input
    rig: str | None = None       # BVH naming table (msq/io/rigs/*.yaml name or a path)
    fps: float | None = None     # override the input's frame rate
    resample: float | None = None  # resample to this frame rate before writing
    text: str | None = None      # description to store with the motion


@dataclass
class InfoConfig:
    input: str = "???"           # a motion file: .npz, .bvh, .npy (HumanML3D) or .amc (asf=)
    asf: str | None = None       # skeleton file for .amc input
    rig: str | None = None       # BVH naming table (msq/io/rigs/*.yaml name or a path)
    fps: float | None = None     # override the file's frame rate


OUTPUT_SUFFIXES = (".npz", ".bvh")


def _tasks():
    # imported when a generation verb runs, so `msq info` does not load torch
    import msq.tasks.cli

    return msq.tasks.cli


def _rate(key: str, value: float | None) -> None:
    """A frame rate given on the command line must be a positive number."""
    if value is not None and not value > 0:
        raise ValueError(f"{key}={value:g}: expected a positive frame rate (frames per second)")


def convert(overrides: list[str]) -> None:
    from msq.io import read_motion, save_bvh
    from msq_hsi.atomic import check_output

    cfg = compose("convert", overrides, ConvertConfig)
    _rate("fps", cfg.fps)
    _rate("resample", cfg.resample)
    out = check_output(cfg.output, "output", OUTPUT_SUFFIXES)
    motion = read_motion(cfg.input, asf=cfg.asf, rig=cfg.rig, fps=cfg.fps)
    if cfg.resample is not None:
        motion = motion.resample(cfg.resample)
    if cfg.text is not None:
        motion = motion.copy(text=cfg.text)
    if out.suffix.lower() == ".bvh":
        save_bvh(motion, out)
    else:
        out = motion.save(out)
    print(f"{cfg.input} -> {out}: {motion}")


def info(overrides: list[str]) -> None:
    from msq.io import read_motion
    from msq.skeleton import standing_height

    cfg = compose(None, overrides, InfoConfig, name="info")
    _rate("fps", cfg.fps)
    motion = read_motion(cfg.input, asf=cfg.asf, rig=cfg.rig, fps=cfg.fps)
    print(motion)
    print(f"standing height {standing_height(motion.joints):.3f} m; meta {motion.meta}")


def _schema(module: str, name: str, config: str | None = None) -> Keys:
    """The `--help` keys of a verb whose schema lives in `module` (imported only for --help)."""
    import importlib

    return Keys(getattr(importlib.import_module(module), name), config)


COMMANDS = {
    "convert": Command("BVH/AMC/NPZ/HumanML3D .npy -> Motion NPZ or BVH (configs/convert.yaml)",
                       convert, lambda: Keys(ConvertConfig, "convert")),
    "info": Command("print a motion file's frames, rate, height and provenance: input=FILE",
                    info, lambda: Keys(InfoConfig)),
    "compose": Command("compose two motions' MSQ tokens: mode=temporal at=F | mode=spatial "
                       "scale=S (a=, b=, checkpoint=, out=) [reharmonise=true generator=DIR "
                       "text= window= width=]",
                       # imported when the verb runs, so `msq info` does not load torch
                       lambda o: __import__("msq.compose", fromlist=["main"]).main(o),
                       lambda: _schema("msq.compose", "ComposeConfig")),
    "generate": Command("text -> motion: text=\"...\" [length=FRAMES] out=F.npz [video=F.mp4] "
                        "[checkpoint=DIR steps= cfg= temperature= top_k= seed= num=N] "
                        "(configs/generate.yaml)", lambda o: _tasks().generate_main(o),
                        lambda: _schema("msq.task_configs", "GenerateConfig", "generate")),
    "control": Command("pelvis trajectory control: trajectory=T.npy [text=...] out=F.npz "
                       "(configs/control.yaml); prints the pelvis error in cm",
                       lambda o: _tasks().control_main(o),
                       lambda: _schema("msq.task_configs", "ControlConfig", "control")),
    "inpaint": Command("regenerate part of a motion: source=F mode=prefix|suffix|inbetween|"
                       "upper|lower [keep=0.3] [text=...] out=F.npz (configs/inpaint.yaml)",
                       lambda o: _tasks().inpaint_main(o),
                       lambda: _schema("msq.task_configs", "InpaintConfig", "inpaint")),
    "edit": Command("text-based editing: source=F text=\"...\" out=F.npz with an edit bundle "
                    "(configs/edit.yaml)", lambda o: _tasks().edit_main(o),
                    lambda: _schema("msq.task_configs", "EditConfig", "edit")),
    "train-tokenizer": Command("train the MSQ tokenizer: data=DIR out=DIR steps=N "
                               "[representation=h3d263|joints66] (configs/train/tokenizer.yaml)",
                               lambda o: __import__("msq.train.train_tokenizer",
                                                    fromlist=["main"]).main(o),
                               lambda: _schema("msq.train.train_tokenizer", "TrainConfig",
                                               "train/tokenizer")),
    "train-transformer": Command("train the masked transformer: data=DIR out=DIR steps=N "
                                 "[task=t2m|edit] (configs/train/transformer.yaml)",
                                 lambda o: __import__("msq.train.train_transformer",
                                                      fromlist=["main"]).main(o),
                                 lambda: _schema("msq.train.train_transformer", "TrainConfig",
                                                 "train/transformer")),
    "evaluate-tasks": Command("the motion-task table (t2m, control, inpainting, editing): "
                              "[checkpoint=DIR edit_checkpoint=DIR|null limit=N out=STEM "
                              "force=true] (configs/eval/tasks.yaml)",
                              lambda o: __import__("msq.eval.tasks", fromlist=["main"]).main(o),
                              lambda: _schema("msq.eval.tasks_config", "TasksEvalConfig",
                                              "eval/tasks")),
    "evaluate-prompts": Command("the everyday prompt suite with physical checks: "
                                "[checkpoint=DIR samples=3 suite=YAML out=STEM] "
                                "(configs/eval/prompts.yaml)",
                                lambda o: __import__("msq.eval.prompts",
                                                     fromlist=["main"]).main(o),
                                lambda: _schema("msq.eval.prompts", "PromptsEvalConfig",
                                                "eval/prompts")),
    "train-evaluator": Command("train the text-motion evaluator: data=DIR heldout=DIR out=DIR "
                               "(configs/eval/evaluator.yaml)",
                               lambda o: __import__("msq.eval.train_evaluator",
                                                    fromlist=["main"]).main(o),
                               lambda: _schema("msq.eval.train_evaluator", "EvalTrainConfig",
                                               "eval/evaluator")),
    "reconstruct": Command("tokenize and decode a motion: checkpoint=DIR input=FILE "
                           "(.bvh|.npz|.npy|.amc) [out=FILE.npz] [fps=F] [render=SIDE.mp4]; "
                           "prints MPJPE",
                           lambda o: __import__("msq.train.evaluate",
                                                fromlist=["reconstruct"]).reconstruct(o),
                           lambda: _schema("msq.train.evaluate", "ReconstructConfig")),
}


def main(argv: list[str] | None = None) -> int:
    return main_for("msq", COMMANDS, argv)


if __name__ == "__main__":
    sys.exit(main())
