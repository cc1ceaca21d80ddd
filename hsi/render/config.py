"""The renderer's options and its prepared job: `RenderConfig` (configs/render/default.yaml),
`render_config(overrides)`, and `RenderJob`, everything one render needs, checked before the first
frame. The drawing modules (`hsi.render.gl`, `hsi.render.overlay`) and the public API
(`hsi.render.renderer`) all import this one; it imports neither of them."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from hsi.render.backend import BACKENDS
from hsi.render.cameras import KINDS, CameraError, CameraTrack


class RenderError(ValueError):
    """Render inputs that cannot be drawn (unknown target, bad output, ...)."""


@dataclass
class Colours:
    """RGB in [0, 1] (caption_band is RGBA)."""

    background: list[float] = field(default_factory=lambda: [1.0, 1.0, 1.0])
    body: list[float] = field(default_factory=lambda: [0.90, 0.45, 0.20])
    gt_body: list[float] = field(default_factory=lambda: [0.25, 0.50, 0.90])
    target: list[float] = field(default_factory=lambda: [1.0, 0.80, 0.05])
    target_strength: float = 0.55
    trail: list[float] = field(default_factory=lambda: [0.80, 0.15, 0.10])
    gt_trail: list[float] = field(default_factory=lambda: [0.15, 0.30, 0.80])
    skeleton: list[float] = field(default_factory=lambda: [0.10, 0.10, 0.10])
    caption_text: list[float] = field(default_factory=lambda: [1.0, 1.0, 1.0])
    caption_band: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0, 0.55])

    def __post_init__(self) -> None:
        # a colour of the wrong length used to render without complaint (numpy broadcast a
        # 2-list or a 1-list), and values past 1 wrap around in the 8-bit frames
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "target_strength":
                if not 0.0 <= value <= 1.0:
                    raise RenderError(f"colours.target_strength={value}: expected a share in "
                                      "[0, 1]")
                continue
            n = 4 if f.name == "caption_band" else 3
            if len(value) != n or not all(0.0 <= v <= 1.0 for v in value):
                raise RenderError(f"colours.{f.name}={list(value)}: expected "
                                  f"{'[r, g, b, a]' if n == 4 else '[r, g, b]'} in [0, 1]")


@dataclass
class RenderConfig:
    """Options of the renderer: the fields of configs/render/default.yaml (comments there)."""

    width: int = 640
    height: int = 480
    fps: float | None = None
    camera: str = "threequarter"
    yfov_deg: float = 45.0
    margin: float = 0.05
    azimuth_deg: float | None = None
    elevation_deg: float | None = None
    follow_smoothing_s: float = 0.5
    pose: list[float] | None = None
    eye: list[float] | None = None
    look_at: list[float] | None = None
    up: list[float] = field(default_factory=lambda: [0.0, 0.0, 1.0])
    backend: str = "auto"
    fast: bool = True
    cutaway: bool = True
    double_sided: bool = False
    body_sections: int = 12
    skeleton: bool = False
    trail: bool = True
    caption: bool = True
    timestamp: bool = True
    ambient: float = 0.35
    key_light: float = 2.6
    fill_light: float = 1.0
    colours: Colours = field(default_factory=Colours)

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0:
            raise CameraError(f"render resolution must be positive, got {self.width}x{self.height}")
        if not 0.0 < self.yfov_deg < 180.0:
            raise CameraError(f"yfov_deg must be in (0, 180), got {self.yfov_deg}")
        if not 0.0 <= self.margin < 0.5:
            raise CameraError(f"margin must be in [0, 0.5) of the image, got {self.margin}")
        if self.fps is not None and not (np.isfinite(self.fps) and self.fps > 0):
            raise RenderError(f"render fps must be positive (or null), got {self.fps}")
        if self.camera not in KINDS:
            raise CameraError(f"unknown camera {self.camera!r}; one of {', '.join(KINDS)}")
        if self.body_sections < 3:
            raise RenderError(f"body_sections must be >= 3, got {self.body_sections}")
        if self.backend not in ("auto", *BACKENDS):
            raise RenderError(f"backend must be auto, {' or '.join(BACKENDS)}; got {self.backend}")


@dataclass
class _Root:
    render: RenderConfig = field(default_factory=RenderConfig)


def render_config(overrides: Sequence[str] = ()) -> RenderConfig:
    """configs/render/default.yaml with hydra overrides, `width=320` or `render.width=320`
    (composed as the group `render`, so the same file serves other commands' defaults)."""
    from msq.config import compose

    keyed = [o if o.lstrip("+~").startswith("render.") else
             o[:len(o) - len(o.lstrip("+~"))] + "render." + o.lstrip("+~") for o in overrides]
    return compose("render/default", keyed, _Root).render


@dataclass
class RenderJob:
    """Everything a render needs, checked before the first frame."""

    cfg: RenderConfig
    scene: Any
    joints: list[np.ndarray]  # one (T, 22, 3) per body shown, generated first
    fps: float
    track: CameraTrack
    target_faces: np.ndarray
    keep: np.ndarray
    bounds: np.ndarray
    caption: tuple[int, np.ndarray, np.ndarray] | None
    fast: bool
