"""The tokenizer's configuration (hydra group `tokenizer`, stored in a checkpoint's config.json)
and how a checkpoint's config.json is read back, its output record and its error type; the
model is in msq.tokenizer (which imports this module, never the other way round).

A tokenizer folder (`TOKENIZER_FORMAT`, files by msq.checkpoint): `config.json` holds the
resolved TokenizerConfig and the whole scale preset, `model.safetensors` the float32 weights.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path

from torch import Tensor

from msq.checkpoint import CheckpointError, FolderFormat, read_config, read_section
from msq.fsq import DEFAULT_LEVELS, check_levels
from msq.representation import available_representations
from msq.scales import ScaleConfigError, ScalePreset, get_scale_preset

TOKENIZER_FORMAT = FolderFormat(
    "msq-tokenizer", "tokenizer checkpoint",
    "a tokenizer folder holds config.json and model.safetensors")

DEFAULT_FPS = {"h3d263": 20.0, "joints66": 30.0}
RECON_LOSSES = ("l1", "smooth_l1")


class TokenizerError(ValueError):
    """Input the tokenizer cannot take (wrong width, too short, non-finite, bad ids)."""


@dataclass
class TokenizerConfig:
    """Hydra group `tokenizer` (configs/tokenizer/default.yaml); stored in config.json."""

    representation: str = "h3d263"   # msq.representation name
    fps: float | None = None         # frame rate the features are at; None = 20 h3d263, 30 joints66
    scales: str = "6"                # scale preset: "2" | "4" | "6" | "8" or a YAML path
    width: int = 64                  # conv channels of every encoder and the decoder
    depth: int = 2                   # residual blocks per resolution
    dilation_growth: int = 3         # dilations 1, 3, 9, ...
    down_t: int = 2                  # stride-2 stages: 2**down_t must equal the preset's downsample
    latent_dim: int = 32             # d, the width of z_s and f_s
    levels: list[int] = field(default_factory=lambda: list(DEFAULT_LEVELS))
    scale_levels: list[list[int]] | None = None  # per-scale FSQ levels; None = `levels` for all
    recon_loss: str = "l1"           # "l1" | "smooth_l1"
    commit_weight: float = 0.1       # the 0.1 of Eq. 1
    partial_weight: float = 0.0      # per-scale partial reconstruction term (off)
    velocity_weight: float = 0.0     # velocity term (off)
    root_weight: float = 1.0         # weight of the pelvis-owned channels in rec (1 = Eq. 1)
    drift_weight: float = 0.0        # L1 on the running sum of the integrated channels' error
    root_relative: bool = False      # model joints66 as pelvis + pelvis-relative joints

    def resolved_fps(self) -> float:
        return float(self.fps) if self.fps is not None else DEFAULT_FPS.get(self.representation,
                                                                             20.0)

    def levels_per_scale(self, num_scales: int) -> list[tuple[int, ...]]:
        if self.scale_levels is None:
            return [check_levels(self.levels)] * num_scales
        if len(self.scale_levels) != num_scales:
            raise TokenizerError(f"scale_levels has {len(self.scale_levels)} entries; the scale "
                                 f"preset {self.scales!r} has {num_scales} scales")
        return [check_levels(lv) for lv in self.scale_levels]


@dataclass
class TokenizerOutput:
    """What `MSQTokenizer.forward` returns. Shapes: B batch, T frames, D channels, n latent
    steps, d latent width; per-scale lists are coarse to fine."""

    recon: Tensor               # (B, T, D) raw reconstructed features (0 on padded frames)
    loss: Tensor                # scalar, Eq. 1 plus the optional terms
    losses: dict[str, Tensor]   # "recon", "commit", and "partial"/"velocity" when enabled
    ids: list[Tensor]           # per scale (B, n_s_max) int64, -1 beyond each sample's count
    latents: list[Tensor]       # z_s (B, n, d)
    sums: list[Tensor]          # f_s (B, n, d); sums[-1] is what the decoder saw
    lengths: Tensor             # (B,) frames
    latent_lengths: Tensor      # (B,) n
    token_counts: Tensor        # (B, S) n_s per sample


def tokenizer_config(overrides: Sequence[str] = ()) -> TokenizerConfig:
    """`configs/tokenizer/default.yaml` with hydra overrides (`tokenizer.width=48`, ...)."""
    from msq.config import compose

    @dataclass
    class _Group:
        tokenizer: TokenizerConfig = field(default_factory=TokenizerConfig)

    return compose("tokenizer/default", overrides, _Group).tokenizer


def read_tokenizer_config(directory: str | os.PathLike) -> tuple[TokenizerConfig, ScalePreset]:
    """The TokenizerConfig and scale preset of a tokenizer folder's config.json, checked: known
    config keys, a preset (stored, or else resolved by name) whose name is the config's
    `scales`, a known representation. CheckpointError names the file and what was expected."""
    payload = read_config(directory, TOKENIZER_FORMAT,
                          known_keys={"config", "scale_preset", "feature_dim", "num_parameters"})
    path = Path(directory) / "config.json"
    config = TokenizerConfig(**read_section(payload, "config",
                                            [f.name for f in fields(TokenizerConfig)], path))
    try:
        if "scale_preset" in payload:
            preset = ScalePreset.from_dict(payload["scale_preset"])
        else:
            preset = get_scale_preset(str(config.scales))
    except ScaleConfigError as err:
        raise CheckpointError(f"{path}: {err}") from None
    if str(config.scales) != preset.name:
        raise CheckpointError(f"{path}: config says scales={config.scales!r} but its "
                              f"scale_preset is named {preset.name!r}; expected the same name")
    if config.representation not in available_representations():
        raise CheckpointError(f"{path}: unknown representation {config.representation!r}; "
                              f"expected one of {available_representations()}")
    return config, preset
