"""The motion-task table's settings (configs/eval/tasks.yaml, `msq evaluate-tasks`): the typed
config and the checks made before any model is loaded (`msq.eval.tasks` runs the table)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from msq.config import ConfigError, compose
from msq.task_configs import (
    CONTROL_FIT_ITERS,
    FOOT_FIT_ITERS,
    INPAINT_FIT_ITERS,
    INPAINT_FIT_REG,
)
from msq_hsi.paths import checkpoint_path

SECTIONS = ("t2m", "control", "inpaint", "edit")
INPAINT_MODES = ("prefix", "suffix", "inbetween", "upper", "lower")


@dataclass
class TasksEvalConfig:
    checkpoint: str = "checkpoints/msq-t2m"
    edit_checkpoint: str | None = "checkpoints/msq-edit"
    evaluator: str = "checkpoints/msq-eval"
    heldout: str = "outputs/captions/heldout"
    edits_heldout: str = "outputs/edits/heldout"
    sections: list[str] = field(default_factory=lambda: list(SECTIONS))
    limit: int | None = None
    task_limit: int | None = None
    edit_limit: int | None = None
    repeats: int = 20
    runs: int = 2
    task_runs: int = 1
    mm_texts: int = 20
    mm_gens: int = 6
    batch: int = 32
    steps: int = 5
    cfg_scale: float = 4.0
    temperature: float = 1.0
    precision: str = "fp32"
    control_heading: str = "travel"
    control_root: str = "trajectory"
    control_pelvis_tokens: str = "fit"
    control_fit_iters: int = CONTROL_FIT_ITERS
    control_foot_fit_iters: int = FOOT_FIT_ITERS
    t2m_foot_fit_iters: int = 0
    inpaint_fit_iters: int = INPAINT_FIT_ITERS
    inpaint_fit_reg: float = INPAINT_FIT_REG
    inpaint_fit_feet: bool = False
    edit_steps: int = 1
    edit_cfg: float = 1.0
    edit_remask: float = 1.0
    edit_residual: bool = False
    seed: int = 0
    out: str = "outputs/eval/motion_tasks"
    force: bool = False
    threads: int = 1
    progress: bool = True

    def sampling(self, seed: int, edit: bool = False) -> dict[str, Any]:
        """The sampler arguments of every task call (`edit`: the editing steps and guidance)."""
        return {"steps": self.edit_steps if edit else self.steps,
                "temperature": self.temperature,
                "cfg_scale": self.edit_cfg if edit else self.cfg_scale, "seed": seed,
                "precision": self.precision}


def tasks_config(overrides: list[str]) -> TasksEvalConfig:
    return compose("eval/tasks", overrides, TasksEvalConfig)


def check_config(cfg: TasksEvalConfig) -> None:
    """Every path and count is checked before any work, so a bad run fails in a second."""
    bad = [s for s in cfg.sections if s not in SECTIONS]
    if bad or not cfg.sections:
        raise ConfigError(f"sections={cfg.sections}: expected a non-empty subset of "
                          f"{list(SECTIONS)}")
    need = [("checkpoint", cfg.checkpoint, "config.json", "a generator bundle"),
            ("evaluator", cfg.evaluator, "config.json",
             "an evaluator (python -m msq.eval.train_evaluator)"),
            ("heldout", cfg.heldout, None,
             "a folder of captioned Motion NPZ (tools/make_caption_corpus.py)")]
    if "edit" in cfg.sections and cfg.edit_checkpoint is not None:
        need += [("edit_checkpoint", cfg.edit_checkpoint, "config.json",
                  "an edit bundle (or edit_checkpoint=null to skip editing)"),
                 ("edits_heldout", cfg.edits_heldout, None,
                  "a folder of edit-triplet NPZ (tools/make_edit_corpus.py)")]
    for key, path, inner, what in need:
        p = checkpoint_path(path) if inner else Path(path)
        if not p.is_dir() or (inner and not (p / inner).is_file()):
            raise ConfigError(f"{key}={path}: not found; expected {what}"
                              + (f" (a folder with {inner})" if inner else ""))
    for key in ("repeats", "runs", "task_runs", "batch", "steps", "edit_steps"):
        if getattr(cfg, key) < 1:
            raise ConfigError(f"{key}={getattr(cfg, key)}: expected at least 1")
    for key in ("limit", "task_limit", "edit_limit"):
        v = getattr(cfg, key)
        if v is not None and v < 2:
            raise ConfigError(f"{key}={v}: expected at least 2 (FID needs 2 motions) or null")
    from msq.sampling import PRECISIONS
    from msq.task_configs import HEADINGS, PELVIS_TOKENS, ROOTS, check_fit

    try:
        check_fit(cfg.control_fit_iters, prefix="control_")
        check_fit(cfg.control_foot_fit_iters, prefix="control_", name="foot_fit_iters")
        check_fit(cfg.t2m_foot_fit_iters, prefix="t2m_", name="foot_fit_iters")
        check_fit(cfg.inpaint_fit_iters, cfg.inpaint_fit_reg, prefix="inpaint_")
    except ValueError as err:
        raise ConfigError(str(err)) from None

    for key, value, allowed in (("precision", cfg.precision, PRECISIONS),
                                ("control_heading", cfg.control_heading, HEADINGS),
                                ("control_root", cfg.control_root, ROOTS),
                                ("control_pelvis_tokens", cfg.control_pelvis_tokens,
                                 PELVIS_TOKENS)):
        if value not in allowed:
            raise ConfigError(f"{key}={value!r}: expected one of {list(allowed)}")
    if not 0.0 < cfg.edit_remask <= 1.0:
        raise ConfigError(f"edit_remask={cfg.edit_remask}: expected a fraction in (0, 1]")
    for key in ("temperature", "cfg_scale", "edit_cfg"):
        if not getattr(cfg, key) >= 0:
            raise ConfigError(f"{key}={getattr(cfg, key)}: expected a number >= 0")
    if cfg.threads < 0:
        raise ConfigError(f"threads={cfg.threads}: expected >= 0 (0 = torch's default)")
    from msq_hsi.atomic import check_output

    check_output(f"{cfg.out}.json", "out")  # OUT.json and OUT.md: checked before any work
    if cfg.mm_texts < 1 or cfg.mm_gens < 2:
        raise ConfigError(f"mm_texts={cfg.mm_texts} mm_gens={cfg.mm_gens}: MultiModality needs "
                          "at least 1 text and 2 generations")
