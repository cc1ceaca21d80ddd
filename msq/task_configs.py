"""The typed configs of the generation verbs `msq generate | control | inpaint | edit`
(configs/<verb>.yaml) and the checks that need no model: they import neither torch nor the
tasks, so `msq generate --help` is quick and a bad value fails before anything is loaded."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

from msq_hsi.paths import checkpoint_path

PRECISIONS = ("fp32", "bf16")  # msq.sampling.PRECISIONS (checked equal in the tests)
HEADINGS = ("travel", "none")                       # msq.tasks.control heading=
ROOTS = ("generated", "trajectory", "tokens")       # msq.tasks.control root=
PELVIS_TOKENS = ("fit", "encode")                   # msq.tasks.control pelvis_tokens=


# token fitting (msq.tasks.token_fit): the defaults every entry point takes
CONTROL_FIT_ITERS = 40    # Adam steps fitting control's pelvis tokens to the path
INPAINT_FIT_ITERS = 100   # steps fitting inpainting's generated tokens to the kept part
INPAINT_FIT_REG = 0.1     # weight holding the generated part as sampled in that fit
MAX_FIT_ITERS = 10_000    # more fitting steps than this is a typo, not a setting

# the foot fit (msq.tasks.foot_fit): the generated tokens fitted so planted feet stay still
FOOT_FIT_ITERS = 60         # Adam steps (0 = the tokens as sampled)
FOOT_FIT_HEIGHT = 0.05      # m; a foot this close to the floor counts as planted (the metric's)
FOOT_FIT_SOFTNESS = 0.01    # m; width of the sigmoid that says how planted a foot is
FOOT_FIT_ALLOWANCE = 0.02   # m; the lowest foot may rise to here (or where it was) for free


@dataclass(frozen=True)
class FootFitWeights:
    """The weights of `msq.tasks.foot_fit.foot_fit_loss` (each term in its own unit: m, m,
    m/s, m). One set for text-to-motion and control: measured on held-out windows (README,
    "Foot fit")."""

    path: float = 1.0     # root distance from the path to follow
    pose: float = 1.0     # pelvis-relative joint change from the sampled motion
    skate: float = 2.0    # planted-weighted foot speed
    ground: float = 30.0  # the lowest foot rising off the ground it had


@dataclass
class SamplingConfig:
    checkpoint: str = "checkpoints/msq-t2m"  # generator bundle (msq.transformer_io)
    text_model: str | None = None            # text-encoder folder; None = the bundle's
    out: str = "???"                         # output Motion NPZ
    video: str | None = None                 # optional MP4 of the result
    steps: int = 5                           # K sampling iterations (>= 1)
    cfg: float = 4.0                         # classifier-free guidance scale (1 = none)
    temperature: float = 1.0                 # sampling temperature (>= 0; 0 = greedy: argmax)
    top_k: int | None = None                 # sample among the k most likely codes; None = all
    seed: int = 0                            # seed of the sampler (the same seed, the same ids)
    precision: str = "fp32"                  # fp32 | bf16 (autocast; faster, not bit-exact)
    cleanup: bool = False                    # foot contact cleanup (msq.foot_cleanup)

    def sampling(self) -> dict:
        """The keyword arguments every task function takes for its sampler."""
        return {"steps": self.steps, "temperature": self.temperature, "top_k": self.top_k,
                "cfg_scale": self.cfg, "seed": self.seed, "precision": self.precision}


@dataclass
class GenerateConfig(SamplingConfig):
    text: str = "???"           # the description
    length: int | None = None   # frames at the tokenizer's fps; None = the length estimator
    num: int = 1                # samples of the text (outputs OUT_0.npz, OUT_1.npz, ...)
    foot_fit_iters: int = 0     # foot-fit steps (msq.tasks.foot_fit; FOOT_FIT_ITERS = 60 is
    #                             the measured setting); 0 = the tokens as sampled


@dataclass
class ControlConfig(SamplingConfig):
    trajectory: str = "???"     # .npy (T, 3) pelvis positions, metres, z-up, 20 fps
    text: str | None = None     # optional description
    length: int | None = None   # frames >= T (padding beyond the trajectory); None = T
    heading: str = "travel"     # travel (root faces where the pelvis goes) | none (root rotation 0)
    root: str = "trajectory"    # trajectory (pelvis follows exactly) | tokens | generated
    pelvis_tokens: str = "fit"  # fit (pelvis tokens fitted to the path) | encode (encoder's ids)
    fit_iters: int = CONTROL_FIT_ITERS  # fitting steps (pelvis_tokens=fit)
    foot_fit_iters: int = FOOT_FIT_ITERS    # foot-fit steps (msq.tasks.foot_fit); 0 = as sampled


@dataclass
class InpaintConfig(SamplingConfig):
    source: str = "???"         # .npz, .bvh or HumanML3D .npy motion
    mode: str = "prefix"        # prefix | suffix | inbetween | upper | lower
    text: str | None = None     # optional description
    keep: float | None = None   # temporal modes: fraction of frames kept (default 0.3)
    fps: float | None = None    # the source's frame rate when its file stores none
    fit_iters: int = INPAINT_FIT_ITERS  # steps fitting the generated tokens to the kept part
    fit_reg: float = INPAINT_FIT_REG    # how strongly that fit holds the generated part
    fit_feet: bool = False              # that fit also keeps planted feet still (foot fit terms)


@dataclass
class EditConfig(SamplingConfig):
    source: str = "???"         # .npz, .bvh or HumanML3D .npy motion
    text: str = "???"           # the edit, e.g. "raise the left arm higher"
    fps: float | None = None    # the source's frame rate when its file stores none
    steps: int = 1              # the paper predicts the edit in a single iteration
    remask: float = 1.0         # fraction of the source's tokens redrawn (1 = all)
    residual: bool = False      # output = source + decode(edit) - decode(source tokens)
    cfg: float = 1.0            # classifier-free guidance scale (1 = none)
    checkpoint: str = "checkpoints/msq-edit"  # a bundle trained with task=edit


def check_sampling(steps: int, temperature: float, top_k: int | None, cfg: float,
                   precision: str, cfg_key: str = "cfg") -> None:
    """ValueError naming the first sampler setting no run can use."""
    if steps < 1:
        raise ValueError(f"steps={steps}: expected at least 1 sampling iteration")
    if not (math.isfinite(temperature) and temperature >= 0):
        raise ValueError(f"temperature={temperature:g}: expected a number >= 0 (0 = greedy: "
                         "the most likely code; 1 = the model's distribution)")
    if top_k is not None and top_k < 1:
        raise ValueError(f"top_k={top_k}: expected at least 1 code (null = all codes)")
    if not (math.isfinite(cfg) and cfg >= 0):
        raise ValueError(f"{cfg_key}={cfg:g}: expected a guidance scale >= 0 (1 = no guidance)")
    if precision not in PRECISIONS:
        raise ValueError(f"precision={precision!r}: expected one of {list(PRECISIONS)}")


def frame_range(checkpoint: str) -> tuple[int, int] | None:
    """The lengths (frames) the bundle at `checkpoint` generates, read from its config.json
    files without loading it; None when they cannot be read (loading then says why)."""
    folder = checkpoint_path(checkpoint)
    try:
        bundle = json.loads((folder / "config.json").read_text())
        tokenizer = json.loads((folder / "tokenizer" / "config.json").read_text())
        low = 2 ** int(tokenizer["config"]["down_t"])
        high = int(bundle["transformer"]["max_steps"]) * low
        meta = (bundle.get("meta") or {}).get("max_frames")
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return low, min(high, int(meta)) if meta else high




def check_fit(fit_iters: object, fit_reg: object = 0.0, prefix: str = "",
              name: str = "fit_iters") -> None:
    """ValueError naming the first token-fitting setting (msq.tasks.token_fit) no run can use:
    `fit_iters` (called `prefix + name`) an integer 0..MAX_FIT_ITERS, `fit_reg` a finite
    number >= 0."""
    if isinstance(fit_iters, bool) or not isinstance(fit_iters, int) or not (
            0 <= fit_iters <= MAX_FIT_ITERS):
        raise ValueError(f"{prefix}{name}={fit_iters!r}: expected a whole number of fitting "
                         f"steps from 0 (no fitting) to {MAX_FIT_ITERS}")
    if isinstance(fit_reg, bool) or not isinstance(fit_reg, (int, float)) or not (
            math.isfinite(fit_reg) and fit_reg >= 0):
        raise ValueError(f"{prefix}fit_reg={fit_reg!r}: expected a finite weight >= 0")


def check_length(length: int | None, checkpoint: str, key: str = "length") -> None:
    """A `length=` no bundle (or not the one at `checkpoint`) can generate, before loading."""
    if length is None:
        return
    if length < 1:
        raise ValueError(f"{key}={length}: expected a positive number of frames (null = the "
                         "bundle's length estimator)")
    found = frame_range(checkpoint)
    if found and not found[0] <= length <= found[1]:
        raise ValueError(f"{key}={length} frames: the model supports {found[0]}..{found[1]} "
                         f"frames ({checkpoint})")
