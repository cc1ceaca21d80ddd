"""Body-part scales of the MSQ tokenizer (DESIGN.md "Scales", the paper's Table A1).

A scale is a cumulative group of body parts (msq.skeleton.BODY_PARTS) plus its token count for the
reference window (196 frames = 49 latent steps at the tokenizer's 4x downsampling). Presets live as
YAML data in `configs/scales/{2,4,6,8}.yaml` (the hydra config group `scales`); a user YAML file
or a mapping with the same keys works too:

    name: "6"            # optional; defaults to the file name
    ref_frames: 196      # the window the token counts are given for
    downsample: 4        # temporal downsampling of the tokenizer's encoders
    scales:              # coarse to fine; each lists every part it covers ("all" = whole body)
      - {parts: [pelvis], ref_tokens: 16}
      - ...

Scales are indexed from 0 (`preset.scales[i].index == i`), the position in every per-scale list
this module returns; the paper's "scale 1" is index 0.
"""

from __future__ import annotations

import numbers
import os
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

from msq.skeleton import BODY_PARTS, LOWER_BODY, UPPER_BODY
from msq_hsi.paths import config_file

if TYPE_CHECKING:  # runtime needs only `channel_joint` / `channels`, so no import cycle risk
    from msq.representation.base import Representation

PRESET_NAMES: tuple[str, ...] = ("2", "4", "6", "8")
DEFAULT_PRESET = "6"
ALL_PARTS: tuple[str, ...] = tuple(BODY_PARTS)  # canonical order: pelvis, torso, legs, arms, head

_PRESET_KEYS = {"name", "description", "ref_frames", "downsample", "scales"}
_SCALE_KEYS = {"parts", "ref_tokens"}


class ScaleConfigError(ValueError):
    """A scale preset (name, YAML file or mapping) that does not describe valid MSQ scales."""


def _as_int(value: Any, where: str, minimum: int = 1) -> int:
    # bool is an Integral; "true" in YAML must not pass as 1
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise ScaleConfigError(f"{where}: expected an integer >= {minimum}, got {value!r}")
    return int(value)


def _expand_parts(parts: Any, where: str) -> tuple[str, ...]:
    """Part names (or "all") -> the distinct parts in canonical order."""
    names = [parts] if isinstance(parts, str) else parts
    if not isinstance(names, Sequence) or isinstance(names, bytes) or len(names) == 0:
        raise ScaleConfigError(f"{where}: expected a non-empty list of body parts, got {parts!r}")
    wanted: set[str] = set()
    for part in names:
        if part == "all":
            wanted.update(ALL_PARTS)
        elif isinstance(part, str) and part in BODY_PARTS:
            wanted.add(part)
        else:
            raise ScaleConfigError(
                f"{where}: unknown body part {part!r}; known: {list(ALL_PARTS)} or 'all'"
            )
    return tuple(p for p in ALL_PARTS if p in wanted)


@dataclass(frozen=True)
class Scale:
    """One scale: its 0-based `index`, the body `parts` it covers (canonical order; "all" is
    expanded), their sorted `joints`, and `ref_tokens`, its token count for the reference window.
    """

    index: int
    parts: tuple[str, ...]
    ref_tokens: int
    joints: tuple[int, ...] = field(init=False)

    def __post_init__(self) -> None:
        where = f"scale {self.index!r}"
        object.__setattr__(self, "index", _as_int(self.index, f"{where} index", minimum=0))
        object.__setattr__(self, "parts", _expand_parts(self.parts, f"{where} parts"))
        object.__setattr__(self, "ref_tokens", _as_int(self.ref_tokens, f"{where} ref_tokens"))
        joints = sorted(j for p in self.parts for j in BODY_PARTS[p])
        object.__setattr__(self, "joints", tuple(joints))


@dataclass(frozen=True)
class ScalePreset:
    """The scales of one tokenizer, coarse to fine, with the window their token counts refer to.

    Invariants (checked on construction, `ScaleConfigError` otherwise): at least one scale;
    `scales[i].index == i`; each scale's parts include the previous scale's; the last scale covers
    the whole body (otherwise some channels would never be encoded); no scale has more reference
    tokens than the reference window has latent steps.
    """

    name: str
    scales: tuple[Scale, ...]
    ref_frames: int = 196
    downsample: int = 4

    def __post_init__(self) -> None:
        where = f"scale preset {self.name!r}"
        object.__setattr__(self, "scales", tuple(self.scales))
        object.__setattr__(self, "ref_frames", _as_int(self.ref_frames, f"{where}: ref_frames"))
        object.__setattr__(self, "downsample", _as_int(self.downsample, f"{where}: downsample"))
        if not self.scales:
            raise ScaleConfigError(f"{where}: needs at least one scale")
        for i, scale in enumerate(self.scales):
            if not isinstance(scale, Scale) or scale.index != i:
                raise ScaleConfigError(f"{where}: entry {i} must be a Scale with index {i}")
            if i > 0 and not set(self.scales[i - 1].parts) <= set(scale.parts):
                missing = sorted(set(self.scales[i - 1].parts) - set(scale.parts))
                raise ScaleConfigError(
                    f"{where}: scales must be cumulative, but scale {i} {list(scale.parts)} "
                    f"drops {missing} of scale {i - 1}"
                )
            if scale.ref_tokens > self.ref_steps:
                raise ScaleConfigError(
                    f"{where}: scale {i} has {scale.ref_tokens} reference tokens, more than the "
                    f"{self.ref_steps} latent steps of a {self.ref_frames}-frame window"
                )
        if self.scales[-1].parts != ALL_PARTS:
            last = list(self.scales[-1].parts)
            raise ScaleConfigError(f"{where}: the last scale must cover the whole body, got {last}")

    # ---- sizes -------------------------------------------------------------------------------

    @property
    def ref_steps(self) -> int:
        """Latent steps of the reference window: `ceil(ref_frames / downsample)` (49 for 196/4)."""
        return self.latent_steps(self.ref_frames)

    def latent_steps(self, num_frames: int) -> int:
        """Latent steps `n = ceil(num_frames / downsample)` of a window: rounding up, because the
        encoder's strided convolutions keep a partial last block (pad, never drop, frames)."""
        num_frames = _as_int(num_frames, "num_frames")
        return -(-num_frames // self.downsample)

    def token_counts(self, num_frames: int) -> list[int]:
        """Tokens per scale for a `num_frames` window.

        With `n = latent_steps(num_frames)` and `n_ref = ref_steps`, scale s gets
        `n_s = clip(round_half_up(ref_tokens_s * n / n_ref), 1, n)`: the reference counts in
        proportion, at least one token, and never more tokens than latent steps. For
        `num_frames == ref_frames` this is exactly the table. Integer arithmetic, so no float
        rounding surprises.
        """
        n = self.latent_steps(num_frames)
        n_ref = self.ref_steps
        return [min(n, max(1, (2 * s.ref_tokens * n + n_ref) // (2 * n_ref))) for s in self.scales]

    # ---- channels ----------------------------------------------------------------------------

    def channels(self, representation: Representation) -> list[np.ndarray]:
        """Per scale, the sorted channel indices `(C_s,)` int64 of `representation` that belong to
        the scale's joints. Root channels come with the pelvis and foot contacts with the legs
        because that is who owns them in `representation.channel_joint`."""
        return [np.asarray(representation.channels(s.joints), dtype=np.int64) for s in self.scales]

    # ---- container protocol ------------------------------------------------------------------

    def __len__(self) -> int:
        return len(self.scales)

    def __iter__(self) -> Iterator[Scale]:
        return iter(self.scales)

    def __getitem__(self, index: int) -> Scale:
        return self.scales[index]

    # ---- (de)serialisation -------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """Plain data (the YAML layout), e.g. for a tokenizer's config.json; `from_dict` inverts."""
        return {
            "name": self.name,
            "ref_frames": self.ref_frames,
            "downsample": self.downsample,
            "scales": [{"parts": list(s.parts), "ref_tokens": s.ref_tokens} for s in self.scales],
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], name: str | None = None) -> ScalePreset:
        """A preset from the YAML layout (a dict or a hydra/omegaconf DictConfig). `name`
        overrides/supplies the preset's name; unknown keys are errors (they are usually typos)."""
        if not isinstance(data, Mapping):
            raise ScaleConfigError(f"scale preset: expected a mapping, got {type(data).__name__}")
        label = name if name is not None else data.get("name", "<mapping>")
        where = f"scale preset {str(label)!r}"
        unknown = set(data) - _PRESET_KEYS
        if unknown:
            raise ScaleConfigError(
                f"{where}: unknown keys {sorted(unknown)}; expected {sorted(_PRESET_KEYS)}"
            )
        entries = data.get("scales")
        if not isinstance(entries, Sequence) or isinstance(entries, str) or not entries:
            raise ScaleConfigError(f"{where}: 'scales' must be a non-empty list")
        scales = []
        for i, entry in enumerate(entries):
            if not isinstance(entry, Mapping) or set(entry) != _SCALE_KEYS:
                raise ScaleConfigError(
                    f"{where}: scale {i} must have exactly the keys {sorted(_SCALE_KEYS)}, "
                    f"got {entry!r}"
                )
            try:
                scales.append(Scale(i, entry["parts"], entry["ref_tokens"]))
            except ScaleConfigError as err:
                raise ScaleConfigError(f"{where}: {err}") from None
        return cls(
            name=str(label),
            scales=tuple(scales),
            ref_frames=data.get("ref_frames", 196),
            downsample=data.get("downsample", 4),
        )

    @classmethod
    def from_yaml(cls, path: str | os.PathLike) -> ScalePreset:
        """A preset from a YAML file in the layout above; the name defaults to the file's stem."""
        path = Path(path)
        try:
            data = yaml.safe_load(path.read_text())
        except (OSError, yaml.YAMLError) as err:
            raise ScaleConfigError(f"cannot read scale preset {str(path)!r}: {err}") from None
        if not isinstance(data, Mapping):
            raise ScaleConfigError(f"scale preset {str(path)!r}: expected a YAML mapping")
        return cls.from_dict(data, name=str(data.get("name", path.stem)))


@cache
def _builtin_preset(name: str) -> ScalePreset:
    path = config_file("scales", f"{name}.yaml")
    if not path.is_file():
        raise ScaleConfigError(
            f"built-in scale preset {name!r} not found at {path} (configs/ is read from the "
            "repository root; use an editable install or pass a YAML path)"
        )
    return ScalePreset.from_yaml(path)


def available_scale_presets() -> list[str]:
    """Names of the built-in presets."""
    return list(PRESET_NAMES)


def get_scale_preset(
    name_or_path: str | int | os.PathLike | Mapping[str, Any] | ScalePreset = DEFAULT_PRESET,
) -> ScalePreset:
    """A scale preset: a built-in name ("2", "4", "6" = default, "8"; ints work too), a path to
    a YAML file, a mapping in the YAML layout (e.g. a hydra `cfg.scales`), or a ScalePreset
    (returned as is). Raises ScaleConfigError for anything else."""
    if isinstance(name_or_path, ScalePreset):
        return name_or_path
    if isinstance(name_or_path, Mapping):
        return ScalePreset.from_dict(name_or_path)
    if isinstance(name_or_path, int) and not isinstance(name_or_path, bool):
        name_or_path = str(name_or_path)
    if isinstance(name_or_path, str) and name_or_path in PRESET_NAMES:
        return _builtin_preset(name_or_path)
    if isinstance(name_or_path, str | os.PathLike):
        path = Path(name_or_path).expanduser()
        if path.is_file():
            return ScalePreset.from_yaml(path)
    raise ScaleConfigError(
        f"unknown scale preset {name_or_path!r}: expected one of {list(PRESET_NAMES)} "
        "or the path of an existing YAML file"
    )


def body_mask(representation: Representation, part: str = "upper") -> np.ndarray:
    """`(D,)` bool mask of the channels of `representation` that belong to a body region, for
    spatial inpainting.

    `part`: "upper" = torso + arms + head joints (msq.skeleton.UPPER_BODY), "lower" = pelvis + legs
    (LOWER_BODY), or one body-part name ("pelvis", "legs", ...). Root channels (trajectory, root
    height, root velocities) belong to the pelvis and so to the LOWER body, as do foot contacts:
    "upper" and "lower" partition the channels.
    """
    if part == "upper":
        joints: Sequence[int] = UPPER_BODY
    elif part == "lower":
        joints = LOWER_BODY
    elif part in BODY_PARTS:
        joints = BODY_PARTS[part]
    else:
        raise ValueError(
            f"unknown body region {part!r}; expected 'upper', 'lower' or one of {list(ALL_PARTS)}"
        )
    return np.isin(np.asarray(representation.channel_joint), np.asarray(joints))
