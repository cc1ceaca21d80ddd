"""Units and up axis of a mesh file: `resolve_frame` decides them, `report_frame` says so.

OBJ, PLY, STL and OFF record no unit, and only some exporters say which axis is up; glTF is
metres and y-up by specification. `units` is "auto", "m", "cm", "mm", "in" or a number (metres
per file unit, taken as given); `up` is "auto", "y" or "z" (the file's up axis; y-up files are
turned z-up by `scenes.mesh_io.Y_UP_TO_Z_UP`, which `scenes.mesh_io.apply_frame` applies).

- `units="auto"`: the first unit, in the format's order (glTF: metres first; STL: millimetres
  first, as CAD and 3D-printing tools write it; else m, cm, mm), under which the model has a
  plausible size for one of the kinds of thing it may be (`FURNITURE`, `ROOM`, `SCAN`: a
  layout object is furniture; a file whose name names furniture is furniture; any other file
  may be any of them). Inches are never guessed: every size in inches is also plausible in cm
  or mm. A named unit is checked the same way; an implausible size is `ImplausibleSizeError`,
  naming the measured extent and the `units=` that would fit. A number is not checked.
- `up="auto"`: the format's word (glTF; an exporter named in the header), else the geometry,
  the label's proportions and the format's default, as `scenes.mesh_up.guess_up` explains.

Whatever was inferred rather than given or stated by the format is reported once per file by
`report_frame` as a `FrameGuessWarning` that says what was chosen and why.
"""

from __future__ import annotations

import os
import re
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from scenes.labels import label_class
from scenes.mesh_up import guess_up
from scenes.scene import SceneError

UNIT_SCALE: dict[str, float] = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254}
UNIT_NAMES = {"m": "metres", "cm": "centimetres", "mm": "millimetres", "in": "inches"}
AUTO_ORDER: dict[str, tuple[str, ...]] = {".stl": ("mm", "m", "cm"), ".gltf": ("m", "cm", "mm"),
                                          ".glb": ("m", "cm", "mm")}
DEFAULT_ORDER = ("m", "cm", "mm")


@dataclass(frozen=True)
class SizeRange:
    """Plausible sizes of a kind of thing, metres: the longest side of its footprint and its
    height."""

    what: str
    longest: tuple[float, float]
    height: tuple[float, float]
    max_tallness: float = np.inf  # height / longest side at most

    def fits(self, longest: float, height: float) -> bool:
        return (self.longest[0] <= longest <= self.longest[1]
                and self.height[0] <= height <= self.height[1]
                and height <= self.max_tallness * longest)

    def __str__(self) -> str:
        return (f"{self.what} (longest side {self.longest[0]:g}-{self.longest[1]:g} m, height "
                f"{self.height[0]:g}-{self.height[1]:g} m)")


# Furniture and the props on it: the Sweet Home 3D catalogues run from a 6 cm cupcake to a
# 2.56 m pool table, a 2.36 m wardrobe and 2.17 m kitchen units, Poly Haven's longest sofa is
# 2.73 m; 4 m / 3 m leave room for sectional sofas and floor-to-ceiling units, and stop short
# of the 4.5 m that a 45 cm nightstand in millimetres would measure read as centimetres.
# Flat things may have no height at all (a rug or a picture modelled as one quad).
FURNITURE = SizeRange("a piece of furniture or a prop", (0.05, 4.0), (0.0, 3.0))
# One room: from a 1.5 m WC to a 20 m hall, walls 1-6 m (scans often lose the top of the walls,
# halls are double height; ScanNet rooms are 2-3 m), never more than twice as high as long.
ROOM = SizeRange("a room", (1.5, 20.0), (1.0, 6.0), max_tallness=2.0)
# A whole scan (an apartment, a house, a floor of a building: Matterport3D / HM3D reach tens of
# metres) up to 15 m high (three or four storeys) and wider than high.
SCAN = SizeRange("a whole scan", (3.0, 100.0), (1.0, 15.0), max_tallness=1.0)
ANY_KIND = (FURNITURE, ROOM, SCAN)
_STRUCTURE = {"wall", "floor", "ceiling", "otherstructure"}

# Maya's OBJ exporter states its unit: "This file uses centimeters as units for ..."
_UNIT_WORDS = {"centimeter": "cm", "centimetre": "cm", "millimeter": "mm", "millimetre": "mm",
               "meter": "m", "metre": "m", "inch": "in", "inche": "in"}


class FrameGuessWarning(UserWarning):
    """What `units="auto"` / `up="auto"` chose for a mesh file and why (once per file)."""


class ImplausibleSizeError(SceneError):
    """A model whose size in the given (or every guessable) unit is not a plausible size for
    what it is; the message gives the measured extent and the `units=` to pass."""


@dataclass(frozen=True)
class MeshFrame:
    """How to read a file's coordinates: `scale` metres per file unit (`units` its name, or
    "x<scale>" for a number), `up` the file's up axis ("y" or "z"), why each was chosen, whether
    anything was guessed, and `size` `(3,)`: width, depth, height in metres once read (z-up)
    and multiplied by the caller's `scale`."""

    units: str
    scale: float
    up: str
    units_why: str
    up_why: str
    guessed: bool
    size: tuple[float, float, float]

    def to_dict(self) -> dict[str, Any]:
        return {"units": self.units, "unit_scale": self.scale, "up": self.up,
                "units_why": self.units_why, "up_why": self.up_why,
                "size_m": [round(v, 4) for v in self.size]}


def check_options(units: Any, up: Any, where: str = "") -> None:
    """ValueError naming `where` when `units` or `up` is not one of the accepted values."""
    if up not in ("auto", "y", "z"):
        raise ValueError(f"{where}up: expected 'auto', 'y' or 'z', got {up!r}")
    number = isinstance(units, int | float) and not isinstance(units, bool)
    if not (units == "auto" or units in UNIT_SCALE
            or (number and np.isfinite(units) and units > 0)):
        raise ValueError(f"{where}units: expected 'auto', {', '.join(map(repr, UNIT_SCALE))} or "
                         f"a positive number (metres per file unit), got {units!r}")


def kinds_for(label: str | None) -> tuple[SizeRange, ...]:
    """What a file named `label` may be: furniture when the name names furniture (or a prop),
    else furniture, a room or a whole scan."""
    found = label_class(label) if label else None
    return ANY_KIND if found is None or found in _STRUCTURE else (FURNITURE,)


def file_header(path: str | os.PathLike) -> str:
    """The comments at the head of a mesh file: OBJ `#` lines, PLY `comment` / `obj_info`
    lines, an STL's 80-byte header or `solid` line (first 4 KB only)."""
    with open(path, "rb") as fh:
        head = fh.read(4096).decode("latin-1")
    suffix = Path(path).suffix.lower()
    if suffix == ".stl":
        return head[:80]
    lines = head.splitlines()
    if suffix == ".ply":
        lines = lines[:next((k for k, s in enumerate(lines) if s.strip() == "end_header"),
                            len(lines))]
        return "\n".join(s for s in lines if s.startswith(("comment", "obj_info")))
    return "\n".join(s for s in lines if s.lstrip().startswith("#"))


def resolve_frame(vertices: np.ndarray, faces: np.ndarray, source: str | os.PathLike, *,
                  units: str | float = "auto", up: str = "auto", label: str | None = None,
                  kinds: Sequence[SizeRange] | None = None,
                  scale: float | Sequence[float] = 1.0, header: str | None = None) -> MeshFrame:
    """The units and up axis of a file's geometry (vertices `(V, 3)`, faces `(F, 3)` in file
    coordinates, node transforms applied) following the module rules. `kinds` (default
    `kinds_for(label)`) are what it may be; `scale` `(3,)` or a number multiplies the size
    after reading (a layout object's scale); `header` defaults to `file_header(source)`."""
    check_options(units, up, f"{Path(source).name}: ")
    suffix = Path(source).suffix.lower()
    kinds = tuple(kinds or kinds_for(label))
    extra = np.broadcast_to(np.asarray(scale, float), (3,))
    header = file_header(source) if header is None and Path(source).is_file() else header or ""
    ext = np.ptp(vertices, axis=0) if len(vertices) else np.zeros(3)
    first = (up, "as given", "given") if up != "auto" else \
        guess_up(vertices, faces, suffix, header, label, kinds == (FURNITURE,))
    ups = [first]
    if first[2] in ("proportions", "default"):  # a weak guess: the other axis may fit better
        ups.append(("z" if first[0] == "y" else "y", "", first[2]))
    for k, (axis, up_why, how) in enumerate(ups):
        size = _size(ext, axis) * extra
        chosen = _units(units, suffix, header, size, kinds, _scaled(extra))
        if chosen is None and k + 1 < len(ups):
            continue
        if chosen is None:
            raise ImplausibleSizeError(_implausible(source, units, suffix, ext, first[0], extra,
                                                    kinds))
        if k > 0:
            up_why = (f"{first[1]}, but {first[0]}-up no unit gives a plausible size and "
                      f"{axis}-up one does")
        name, factor, units_why, units_guessed = chosen
        return MeshFrame(name, factor, axis, units_why, up_why,
                         units_guessed or how not in ("given", "format"),
                         tuple(float(v) for v in size * factor))
    raise AssertionError("unreachable")  # pragma: no cover


def _size(ext: np.ndarray, up: str) -> np.ndarray:
    """(width, depth, height) `(3,)` of file extents `(3,)` once read z-up."""
    return np.array([ext[0], ext[2], ext[1]]) if up == "y" else np.asarray(ext, float)


def _fits(size: np.ndarray, kinds: Sequence[SizeRange]) -> SizeRange | None:
    return next((k for k in kinds if k.fits(float(max(size[0], size[1])), float(size[2]))),
                None)


def _scaled(extra: np.ndarray) -> str:
    """" with scale 0.01" (or " with scale 1 x 1 x 2") for a caller's scale `(3,)`, "" for 1."""
    if np.allclose(extra, 1.0):
        return ""
    return f" with scale {extra[0]:g}" if np.ptp(extra) == 0 else f" with scale {_dims(extra, '')}"


def _what(kinds: Sequence[SizeRange]) -> str:
    names = [k.what for k in kinds]
    return names[0] if len(names) == 1 else f"{', '.join(names[:-1])} or {names[-1]}"


def _dims(size: np.ndarray, unit: str = "m") -> str:
    return " x ".join(f"{v:.3g}" for v in size) + (f" {unit}" if unit else "")


def _units(units: str | float, suffix: str, header: str, size: np.ndarray,
           kinds: Sequence[SizeRange], scaled: str = "") -> tuple[str, float, str, bool] | None:
    """(name, metres per unit, why, guessed) or None when nothing plausible is found; `size`
    `(3,)` in file units (times the caller's scale, which `scaled` names)."""
    if not isinstance(units, str):
        return f"x{units:g}", float(units), f"given as {units:g} m per file unit", False
    if units != "auto":
        kind = _fits(size * UNIT_SCALE[units], kinds)
        return None if kind is None else (units, UNIT_SCALE[units], "as given", False)
    stated = _stated_unit(suffix, header)
    order = list(dict.fromkeys([*([stated[0]] if stated else []),
                                *AUTO_ORDER.get(suffix, DEFAULT_ORDER)]))
    for name in order:
        kind = _fits(size * UNIT_SCALE[name], kinds)
        if kind is None:
            continue
        metres = _dims(size * UNIT_SCALE[name])
        if stated and name == stated[0]:
            return name, UNIT_SCALE[name], stated[1], False
        said = f"{stated[1]}; " if stated else f"{suffix.lstrip('.').upper()} records no unit; "
        first = order[0]
        why = (f"{said}in {UNIT_NAMES[first]}{scaled} it would measure "
               f"{_dims(size * UNIT_SCALE[first])}, implausible for {_what(kinds)}; in "
               f"{UNIT_NAMES[name]}{scaled} it is {kind.what} ({metres})" if name != first else
               f"{said}in {UNIT_NAMES[name]}{scaled} it is {kind.what} ({metres})")
        return name, UNIT_SCALE[name], why, True
    return None


def _stated_unit(suffix: str, header: str) -> tuple[str, str] | None:
    if suffix in (".gltf", ".glb"):
        return "m", "glTF is metres by specification"
    m = re.search(r"uses (\w+?)s? as units", header, re.IGNORECASE)
    if m and m.group(1).lower() in _UNIT_WORDS:
        return _UNIT_WORDS[m.group(1).lower()], f"the header says {m.group(0)!r}"
    return None


def _implausible(source: str | os.PathLike, units: str | float, suffix: str, ext: np.ndarray,
                 up: str, extra: np.ndarray, kinds: Sequence[SizeRange]) -> str:
    size = _size(ext, up) * extra
    scaled = _scaled(extra)
    what = " or ".join(str(k) for k in kinds)
    order = dict.fromkeys([*AUTO_ORDER.get(suffix, DEFAULT_ORDER), "in"])
    fit = next((f"pass units={u!r} ({_dims(size * UNIT_SCALE[u])})" for u in order
                if u != units and _fits(size * UNIT_SCALE[u], kinds) is not None), None)
    hint = fit or ("no unit makes it plausible; pass units=<metres per file unit> to take it "
                   "as it is")
    if units == "auto":
        readings = ", ".join(f"in {n} {_dims(size * f)}" for n, f in UNIT_SCALE.items())
        return (f"{source}: the model measures {_dims(size, 'file units')} (width x depth x "
                f"height, {up}-up{scaled}): in no unit it is {what} ({readings}); {hint}")
    return (f"{source}: with units={units!r} the model measures "
            f"{_dims(size * UNIT_SCALE[str(units)])} (width x depth x height, {up}-up{scaled}), "
            f"not a plausible size for {what}; {hint}")


# -- reporting ------------------------------------------------------------------------------------
_REPORTED: set[tuple[str, str]] = set()


def frame_message(frame: MeshFrame, source: str | os.PathLike) -> str:
    units = UNIT_NAMES.get(frame.units, f"{frame.scale:g} m per unit")
    return (f"{Path(source).name}: read as {units}, {frame.up}-up "
            f"({_dims(np.asarray(frame.size))}). units: {frame.units_why}. up: {frame.up_why}. "
            f"Pass units= and up= to choose yourself.")


def report_frame(frame: MeshFrame, source: str | os.PathLike, stacklevel: int = 3) -> None:
    """One `FrameGuessWarning` per file and message per process, when something was guessed."""
    if not frame.guessed:
        return
    message = frame_message(frame, source)
    key = (str(Path(source).resolve()), message)
    if key in _REPORTED:
        return
    _REPORTED.add(key)
    warnings.warn(message, FrameGuessWarning, stacklevel=stacklevel)


def forget_reports() -> None:
    """Forget which files were reported (the next load reports again; for tests)."""
    _REPORTED.clear()
