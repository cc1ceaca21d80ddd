"""The one training loop of every trainer (tokenizer, transformer, evaluator, and the stage 1 /
stage 2 models), nanoGPT-style, with the lr schedule and the settings check. Beside it:
msq.train.resume (the checkpoint folder), msq.train.distributed (DDP), msq.train.csvlog (the
CSV and the curves PNG).

A trainer builds its config, data and model, then hands the loop its pieces (`LoopHooks`):

    hooks = LoopHooks(batches=..., per_epoch=..., loss=..., export=...)
    result = run_loop(cfg, "train-tokenizer", model, optimizer, hooks, dist)

and the loop, top to bottom: check the settings (`check_settings`: steps, batch_size, ... are
refused with a clear error before anything is trained) -> resume from `out/ckpt` when there is
one -> per step: lr (linear warm-up, then cosine to `min_lr`: a pure function of the step),
the trainer's batch, its loss, backward, clipping, optimizer step, its after-step hook (EMA)
-> a CSV row every `log_every` steps (its figures, items/s, elapsed, held-out figures every
`eval_every`) -> a checkpoint every `save_every` steps -> stop when done, over budget or
interrupted -> export, curves, DDP replica check.

Folders (`RunPaths`, under `out`):
    ckpt/       the exact-resume checkpoint (msq.train.resume), replaced atomically at each save
    final/      the loadable model, written ONLY when the run completed all its `steps`
    latest/     the loadable model of a run not yet completed: written at every periodic save,
                at a budget stop (`max_minutes`, `stop_at`) and on Ctrl-C; removed once `final/`
                is written. So a folder named `final` is always a finished run, and no loader
                needs a marker to tell (the evaluator keeps its shipped layout: final = out).
    metrics.csv one row per logged step; on resume the rows past the checkpoint are dropped
    curves.png  the logged losses and the lr
Both exports replace their folder as a whole (`resume.replace_folder`).

Exact resume: the lr is a function of the step, the data order a function of (seed, epoch) and
the position (epoch, batch), and the checkpoint holds the weights, the optimizer, the RNG
states and the trainer's extras; evaluation and export run on a forked RNG, so how often they
run changes nothing. N straight steps and N/2 + resume + N/2 give bit-identical weights on CPU.

Ctrl-C (SIGINT), or SIGTERM as torchrun and batch schedulers send it, is not a traceback: the
step in progress finishes, every rank stops at the same step, the checkpoint and `latest/` are
written, one line "interrupted at step N; resume with the same command" is printed, and the
run ends with `TrainingInterrupted` (a SystemExit, code 130). A second signal acts at once.

DDP (torchrun): rank 0 alone writes files; ranks agree every step on stopping (`any_rank`), and
`finish_distributed` checks at the end that the replicas hold the same weights.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, is_dataclass
from pathlib import Path
from typing import Any, Protocol

import torch
from torch import Tensor, nn

from msq.checkpoint import CheckpointError
from msq.train import resume as R
from msq.train.csvlog import plot_curves, start_csv
from msq.train.distributed import Dist, any_rank, finish_distributed


class Schedule(Protocol):
    lr: float
    min_lr: float
    warmup: int
    steps: int


class LoopSettings(Schedule, Protocol):
    """The fields of a trainer's config the loop reads (every trainer's TrainConfig has them)."""

    out: str
    batch_size: int           # per process
    grad_clip: float          # max gradient norm; 0 = off
    log_every: int
    eval_every: int           # 0 = never
    save_every: int
    max_minutes: float        # wall budget; 0 = none
    stop_at: int              # pause after this step, lr schedule unchanged; 0 = run to steps
    resume: bool
    progress: bool            # tqdm bar (else a printed line per logged step)


def lr_at(cfg: Schedule, step: int) -> float:
    """Linear warm-up to `lr`, then cosine down to `min_lr` at `steps`."""
    if step < cfg.warmup:
        return cfg.lr * (step + 1) / cfg.warmup
    frac = min(1.0, (step - cfg.warmup) / max(1, cfg.steps - cfg.warmup))
    return cfg.min_lr + 0.5 * (cfg.lr - cfg.min_lr) * (1.0 + math.cos(math.pi * frac))


def check_settings(cfg: LoopSettings) -> None:
    """ValueError naming the first setting a run cannot use (trainers call it first thing)."""
    rules = [("steps", cfg.steps >= 1, "a positive number of optimizer steps (a run of 0 steps "
              "would export an untrained model)"),
             ("batch_size", cfg.batch_size >= 1, "at least 1 item per process"),
             ("lr", cfg.lr > 0, "> 0"), ("min_lr", cfg.min_lr >= 0, ">= 0"),
             ("warmup", cfg.warmup >= 0, ">= 0 steps"), ("grad_clip", cfg.grad_clip >= 0,
                                                          ">= 0 (0 = no clipping)"),
             ("log_every", cfg.log_every >= 1, ">= 1 step"),
             ("save_every", cfg.save_every >= 1, ">= 1 step"),
             ("eval_every", cfg.eval_every >= 0, ">= 0 steps (0 = never)"),
             ("max_minutes", cfg.max_minutes >= 0, ">= 0 (0 = no budget)"),
             ("stop_at", cfg.stop_at >= 0, ">= 0 (0 = run to steps)")]
    threads = getattr(cfg, "threads", 0)
    rules.append(("threads", threads >= 0, ">= 0 torch threads (0 = torch's default)"))
    # optional settings most trainers share: AdamW's betas (torch's own check is an IndexError
    # for one number) and a file limit (0 would read no file and blame the data folder)
    betas = getattr(cfg, "betas", None)
    if betas is not None:
        rules.append(("betas", len(betas) == 2 and all(0 <= b < 1 for b in betas),
                      "two decays [beta1, beta2] in [0, 1), e.g. [0.9, 0.99]"))
    limit = getattr(cfg, "data_limit", None)
    if limit is not None:
        rules.append(("data_limit", limit >= 1, "at least 1 file (null = all)"))
    for name, ok, want in rules:
        if not ok:
            raise ValueError(f"{name}={getattr(cfg, name)}: expected {want}")
    from msq_hsi.atomic import check_folder

    check_folder(cfg.out)  # a file in the way or a read-only folder: before any data is read


def check_fields(obj: Any, prefix: str = "", positive: Sequence[str] = (),
                 non_negative: Sequence[str] = (), fractions: Sequence[str] = ()) -> None:
    """ValueError naming the first field of a model config (a trainer's `tokenizer.`,
    `transformer.`, `model.` group: `prefix`) that no model can be built or trained with:
    `positive` sizes >= 1 (or > 0), `non_negative` weights >= 0, `fractions` in [0, 1)."""
    for names, ok, want in ((positive, lambda v: v > 0, "> 0"),
                            (non_negative, lambda v: v >= 0, ">= 0"),
                            (fractions, lambda v: 0 <= v < 1, "a fraction in [0, 1)")):
        for name in names:
            value = getattr(obj, name)
            if not ok(value):  # NaN fails every rule
                raise ValueError(f"{prefix}{name}={value}: expected {want}")


def batches_per_epoch(items: int, batch_size: int, world: int = 1, unit: str = "items") -> int:
    """Full batches per epoch and process; a clear error when there is none (or batch_size < 1)."""
    if batch_size < 1:
        raise ValueError(f"batch_size={batch_size}: expected at least 1 item per process")
    per = (items // world) // batch_size
    if per == 0:
        raise ValueError(f"{items} {unit} give no batch of {batch_size} per process x {world}; "
                         "lower batch_size or add data")
    return per


# ---- what a trainer hands the loop ---------------------------------------------------------

@dataclass(frozen=True)
class RunPaths:
    """Where a run writes (module doc); `under(out)` gives the standard layout."""

    out: Path
    ckpt: Path
    final: Path
    latest: Path

    @classmethod
    def under(cls, out: str | os.PathLike, ckpt: str | os.PathLike | None = None,
              final: str | os.PathLike | None = None) -> RunPaths:
        out = Path(out)
        return cls(out, Path(ckpt) if ckpt else out / "ckpt",
                   Path(final) if final else out / "final", out / "latest")

    @property
    def metrics(self) -> Path:
        return self.out / "metrics.csv"


@dataclass(frozen=True)
class Progress:
    """Where the run stands when it exports: `complete` is True only for the finished run."""

    step: int
    steps: int
    elapsed_s: float
    complete: bool
    evaluated: dict[str, float]   # the latest held-out figures ({} before the first)


@dataclass
class LoopHooks:
    """A trainer's part of the loop. Required: `batches`, `per_epoch`, `loss` and `export`.
    `B` below is the trainer's batch type (anything).

    batches(epoch, skip, rank, world) -> this rank's batches of `epoch` from batch `skip` on
        (a pure function of its arguments and the trainer's seed: that makes resume exact)
    per_epoch: batches per epoch and process (`batches_per_epoch`)
    loss(B) -> {"loss": scalar to backpropagate, other logged figures (`columns`)}: tensors,
        read (synchronised) only on logged steps
    export(folder, Progress) writes the loadable model (out/final or out/latest)
    count(B) -> items in the batch, for `<unit>_per_s`
    evaluate() -> held-out figures named as `val_columns` (lead rank, eval mode is its job)
    after_step() runs after every optimizer step (an EMA update)
    save_extra(ckpt folder) -> JSON state; load_extra(ckpt folder, state): the trainer's own
        resume state (EMA weights, a masking generator)
    curves / curves_label: the CSV columns plotted into curves.png and their axis label
    summary: what the start line says about the model and data
    """

    batches: Callable[[int, int, int, int], Iterable[Any]]
    per_epoch: int
    loss: Callable[[Any], Mapping[str, Tensor]]
    export: Callable[[Path, Progress], None]
    columns: Sequence[str] = ("loss",)
    unit: str = "items"
    count: Callable[[Any], int] = len
    evaluate: Callable[[], Mapping[str, float]] | None = None
    val_columns: Sequence[str] = ()
    after_step: Callable[[], None] | None = None
    save_extra: Callable[[Path], dict[str, Any]] | None = None
    load_extra: Callable[[Path, dict[str, Any]], None] | None = None
    curves: Sequence[str] = ("loss",)
    curves_label: str = "loss"
    summary: str = ""
    header: list[str] = field(init=False)

    def __post_init__(self) -> None:
        if not self.columns or self.columns[0] != "loss":
            raise ValueError(f"LoopHooks.columns must start with 'loss', got {self.columns}")
        self.header = ["step", "lr", *self.columns, f"{self.unit}_per_s", "elapsed_s",
                       *self.val_columns]


@dataclass(frozen=True)
class LoopResult:
    step: int
    complete: bool
    export: Path       # out/final when complete, else out/latest
    stopped_by: str    # "" (complete), "max_minutes" or "stop_at"


class TrainingInterrupted(SystemExit):
    """Ctrl-C ended the run after saving (exit code 130, no traceback)."""


class _StopSignals:
    """SIGINT / SIGTERM while training only set `requested`; the loop stops after the step in
    progress. The handlers are installed only in the main thread (Python's rule) and the
    previous ones come back at the first signal, so a second one acts at once."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __enter__(self) -> _StopSignals:
        self.requested = False
        self._old: dict[int, Any] = {}
        if threading.current_thread() is threading.main_thread():
            self._old = {s: signal.signal(s, self._handle) for s in self.SIGNALS}
        return self

    def _handle(self, signum: int, frame: Any) -> None:
        self.requested = True
        self._restore()

    def _restore(self) -> None:
        for s, old in self._old.items():
            signal.signal(s, old)
        self._old = {}

    def __exit__(self, *exc: object) -> None:
        self._restore()


# ---- the loop ------------------------------------------------------------------------------

def _jsonable(cfg: Any) -> Any:
    return json.loads(json.dumps(asdict(cfg) if is_dataclass(cfg) else vars(cfg), default=str))


def run_loop(cfg: LoopSettings, name: str, module: nn.Module, optimizer: torch.optim.Optimizer,
             hooks: LoopHooks, dist: Dist | None = None, paths: RunPaths | None = None,
             clock_start: float | None = None) -> LoopResult:
    """Train `module` (all of what is trained and checkpointed; its parameters are clipped)
    with `optimizer` to `cfg.steps` (module doc). `clock_start` (a `time.perf_counter()`) is
    where `max_minutes` counts from; None = the start of this loop. `dist` None = a single
    process on the CPU."""
    check_settings(cfg)
    dist = dist or Dist()
    paths = paths or RunPaths.under(cfg.out)
    lead = dist.rank == 0
    step, spent = 0, 0.0
    if cfg.resume and R.has_checkpoint(paths.ckpt):
        try:
            state = R.load_checkpoint(paths.ckpt, module, optimizer, dist.device, hooks.load_extra)
        except CheckpointError as err:
            raise CheckpointError(f"cannot resume from {paths.ckpt} (resume=true): {err}. Start "
                                  "afresh with resume=false or another out=") from None
        step, spent = int(state["step"]), float(state.get("elapsed_s", 0.0))
    if lead:
        paths.out.mkdir(parents=True, exist_ok=True)
        start_csv(paths.metrics, hooks.header, step)
        print(f"{name}: {hooks.summary}{', ' if hooks.summary else ''}{hooks.per_epoch} "
              f"batches/epoch x {dist.world} process(es); from step {step}", flush=True)
    t0 = time.perf_counter() if clock_start is None else clock_start
    evaluated: dict[str, float] = {}

    def elapsed() -> float:
        return spent + time.perf_counter() - t0

    def save(complete: bool) -> None:
        if not lead:
            return
        with torch.random.fork_rng(devices=[dist.device] if dist.device.type == "cuda" else []):
            R.save_checkpoint(paths.ckpt, module, optimizer, {
                "step": step, "epoch": step // hooks.per_epoch, "batch": step % hooks.per_epoch,
                "elapsed_s": elapsed(), "world": dist.world, "config": _jsonable(cfg)},
                dist.device, hooks.save_extra)
            target = paths.final if complete else paths.latest
            info = Progress(step, cfg.steps, elapsed(), complete, dict(evaluated))
            if target == paths.out:  # a trainer whose out folder is the model (the evaluator)
                hooks.export(target, info)
            else:
                R.replace_folder(target, lambda folder: hooks.export(folder, info))
            if complete and paths.latest != paths.out:
                shutil.rmtree(paths.latest, ignore_errors=True)
            plot_curves(paths.metrics, paths.out / "curves.png", hooks.curves, hooks.curves_label)

    if step >= cfg.steps:  # resumed a finished run: nothing to train
        if lead and not (paths.final / "config.json").is_file():
            save(complete=True)
        if lead:
            print(f"{name}: already at step {step} of {cfg.steps}; the model is in {paths.final}")
        finish_distributed(module, dist.world, lead, paths.out)
        return LoopResult(step, True, paths.final, "")

    bar = None
    if lead and cfg.progress:
        from tqdm import tqdm

        bar = tqdm(total=cfg.steps, initial=step, unit="step", dynamic_ncols=True,
                   mininterval=1.0)
    t_log, n_log = time.perf_counter(), 0

    def log(lr: float, figures: Mapping[str, Tensor], evaluate: bool) -> None:
        """One CSV row (and the bar's postfix, or a printed line) for the step just done."""
        nonlocal t_log, n_log
        rate = n_log / max(time.perf_counter() - t_log, 1e-9)
        if evaluate and hooks.evaluate is not None:
            with torch.random.fork_rng(devices=[]):
                evaluated.update(hooks.evaluate())
        vals = {c: float(figures[c].detach()) for c in hooks.columns}
        val = {c: evaluated[c] for c in hooks.val_columns if evaluate and c in evaluated}
        cells = [str(step), f"{lr:.3e}", *(f"{vals[c]:.5f}" for c in hooks.columns),
                 f"{rate:.1f}", f"{elapsed():.1f}",
                 *(f"{val[c]:.5f}" if c in val else "" for c in hooks.val_columns)]
        with paths.metrics.open("a") as fh:
            fh.write(",".join(cells) + "\n")
        if bar is not None:
            bar.set_postfix(loss=f"{vals['loss']:.4f}", **{f"{hooks.unit}_s": f"{rate:.1f}"},
                            refresh=False)
        else:
            shown = "".join(f" {c} {v:.4f}" for c, v in val.items())
            print(f"step {step}/{cfg.steps} loss {vals['loss']:.4f} {rate:.1f} {hooks.unit}/s "
                  f"{elapsed():.0f}s{shown}", flush=True)
        t_log, n_log = time.perf_counter(), 0

    stopped_by, interrupted = "", False
    with _StopSignals() as signals:
        while step < cfg.steps and not (stopped_by or interrupted):
            epoch, skip = divmod(step, hooks.per_epoch)
            seen = 0
            for batch in hooks.batches(epoch, skip, dist.rank, dist.world):
                seen += 1
                lr = lr_at(cfg, step)
                for g in optimizer.param_groups:
                    g["lr"] = lr
                figures = hooks.loss(batch)
                optimizer.zero_grad(set_to_none=True)
                figures["loss"].backward()
                if cfg.grad_clip > 0:
                    nn.utils.clip_grad_norm_(module.parameters(), cfg.grad_clip)
                optimizer.step()
                if hooks.after_step is not None:
                    hooks.after_step()
                step += 1
                n_log += hooks.count(batch) * dist.world
                if bar is not None:
                    bar.update(1)

                # every rank stops at the same step; stop_at pauses a run without changing its
                # lr schedule (resume continues it)
                late, paused, interrupted = any_rank(
                    [cfg.max_minutes > 0 and elapsed() > cfg.max_minutes * 60,
                     0 < cfg.stop_at <= step, signals.requested], dist.world, dist.device)
                done = step >= cfg.steps
                if not done:
                    stopped_by = "max_minutes" if late else "stop_at" if paused else ""
                ending = done or bool(stopped_by) or interrupted
                # held-out figures on their steps and at the end (not on Ctrl-C: stop quickly)
                evaluate = (hooks.evaluate is not None and cfg.eval_every > 0
                            and (step % cfg.eval_every == 0 or (ending and not interrupted)))
                if lead and (step % cfg.log_every == 0 or ending or evaluate):
                    log(lr, figures, evaluate)
                if step % cfg.save_every == 0 or ending:
                    t_save = time.perf_counter()
                    save(complete=done)
                    t_log += time.perf_counter() - t_save  # saving is not training throughput
                if ending:
                    break
            if seen == 0 and step < cfg.steps:
                raise RuntimeError(f"{name}: batches(epoch={epoch}, skip={skip}) yielded no "
                                   f"batch, but per_epoch={hooks.per_epoch}")
    if bar is not None:
        bar.close()
    finish_distributed(module, dist.world, lead, paths.out)
    if interrupted and step < cfg.steps:
        if lead:
            print(f"interrupted at step {step}; resume with the same command", file=sys.stderr,
                  flush=True)
        raise TrainingInterrupted(130)
    if stopped_by and lead:
        print(f"{name}: stopped at step {step} of {cfg.steps} ({stopped_by}); the model so far "
              f"is in {paths.latest}; resume with the same command", flush=True)
    complete = step >= cfg.steps
    return LoopResult(step, complete, paths.final if complete else paths.latest, stopped_by)
