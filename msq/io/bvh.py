"""BVH motion capture files: parser, vectorised forward kinematics, `load_bvh` and `save_bvh`.

The parser accepts any channel order and any rotation order per joint, roots and joints with any
channel count (0 to 6, position channels included), several End Sites per joint and CRLF line
ends. Conventions are the usual ones (and Blender's): a joint's position channels give its local
translation (replacing its OFFSET on the axes they name), the translation is applied before the
rotation, and rotation channels listed as "Zrotation Yrotation Xrotation" mean R = Rz @ Ry @ Rx
(intrinsic rotations in the listed order).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from msq.axes import zup_to_yup
from msq.io.retarget import (
    RetargetError,
    looks_like_tpose,
    resolve_rig,
    restore_offsets,
    to_motion,
)
from msq.kinematics import fit_rest_offsets, inverse_kinematics
from msq.motion import Motion
from msq.skeleton import JOINT_NAMES, NUM_JOINTS, PARENTS
from msq_hsi.atomic import atomic_path

CHANNEL_NAMES = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")


class BVHError(ValueError):
    """A BVH file that cannot be read: carries the path and, where known, the line number."""

    def __init__(self, path: str | os.PathLike, message: str, line: int | None = None):
        self.path = str(path)
        self.line = line
        where = f"{self.path}, line {line}" if line is not None else self.path
        super().__init__(f"{where}: {message}")


class BVHFileNotFoundError(BVHError, FileNotFoundError):
    """A missing BVH file: both a `BVHError` (a ValueError) and a FileNotFoundError."""


@dataclass(frozen=True)
class BVHSkeleton:
    """The HIERARCHY section. End Sites are joints too (no channels, `is_end[j]` True), named
    `<parent>_End` (`<parent>_End2`, ... when a joint has several)."""

    names: tuple[str, ...]
    parents: tuple[int, ...]  # -1 for a root; parents precede children
    offsets: np.ndarray  # (J, 3) file units
    channels: tuple[tuple[str, ...], ...]  # per joint, in file order
    is_end: tuple[bool, ...]

    @property
    def num_channels(self) -> int:
        return sum(len(c) for c in self.channels)

    def rotation_columns(self) -> list[int]:
        """Data-line columns that hold rotation channels."""
        return [k for k, c in enumerate(c for chans in self.channels for c in chans)
                if c.endswith("rotation")]

    def channel_slices(self) -> list[slice]:
        """Where each joint's channels sit in a frame's data line."""
        ends = np.cumsum([len(c) for c in self.channels]).tolist()
        return [slice(e - len(c), e) for c, e in zip(self.channels, ends, strict=True)]


@dataclass(frozen=True)
class BVHData:
    skeleton: BVHSkeleton
    motion: np.ndarray  # (T, C) channel values, file units and degrees
    frame_time: float  # seconds, as the header says
    path: str


class _HierarchyParser:
    def __init__(self, lines: list[str], path: str):
        # (token, line number) pairs; braces are tokens of their own
        self.toks = [(tok, number) for number, line in enumerate(lines, start=1)
                     for tok in line.replace("{", " { ").replace("}", " } ").split()]
        self.pos, self.path = 0, path
        self.names: list[str] = []
        self.parents: list[int] = []
        self.offsets: list[list[float]] = []
        self.channels: list[tuple[str, ...]] = []
        self.is_end: list[bool] = []

    def _line(self) -> int | None:
        if self.pos < len(self.toks):
            return self.toks[self.pos][1]
        return self.toks[-1][1] if self.toks else None

    def _next(self, expected: str) -> str:
        if self.pos >= len(self.toks):
            raise BVHError(self.path, f"unexpected end of file, expected {expected}", self._line())
        tok = self.toks[self.pos][0]
        self.pos += 1
        return tok

    def _expect(self, word: str) -> None:
        line = self._line()
        tok = self._next(repr(word))
        if tok != word:
            raise BVHError(self.path, f"expected {word!r}, found {tok!r}", line)

    def _floats(self, n: int, what: str) -> list[float]:
        line = self._line()
        vals = [self._next(what) for _ in range(n)]
        try:
            return [float(v) for v in vals]
        except ValueError:
            msg = f"expected {n} numbers for {what}, found {vals}"
            raise BVHError(self.path, msg, line) from None

    def _name(self) -> str:
        # a name is the rest of its line (some exporters put spaces in names)
        line = self._line()
        parts = []
        while self.pos < len(self.toks) and self.toks[self.pos][1] == line:
            if self.toks[self.pos][0] == "{":
                break
            parts.append(self.toks[self.pos][0])
            self.pos += 1
        if not parts:
            raise BVHError(self.path, "expected a joint name", line)
        return " ".join(parts)

    def parse(self) -> BVHSkeleton:
        self._expect("HIERARCHY")
        while self.pos < len(self.toks) and self.toks[self.pos][0] == "ROOT":
            self.pos += 1
            self._joint(-1)
        if not self.names:
            raise BVHError(self.path, "expected ROOT after HIERARCHY", self._line())
        return BVHSkeleton(tuple(self.names), tuple(self.parents), np.array(self.offsets),
                           tuple(self.channels), tuple(self.is_end))

    def _add(self, name: str, parent: int, end: bool) -> int:
        self.names.append(name)
        self.parents.append(parent)
        self.offsets.append([0.0, 0.0, 0.0])
        self.channels.append(())
        self.is_end.append(end)
        return len(self.names) - 1

    def _joint(self, parent: int) -> None:
        line = self._line()
        name = self._name()
        if name in self.names:
            raise BVHError(self.path, f"joint name {name!r} is used twice", line)
        j = self._add(name, parent, False)
        self._expect("{")
        n_ends = 0
        while True:
            line = self._line()
            tok = self._next("OFFSET, CHANNELS, JOINT, End Site or '}'")
            if tok == "}":
                return
            if tok == "OFFSET":
                self.offsets[j] = self._floats(3, f"the OFFSET of {name!r}")
            elif tok == "CHANNELS":
                count_tok = self._next("a channel count")
                if not count_tok.isdigit():
                    msg = f"expected a channel count, found {count_tok!r}"
                    raise BVHError(self.path, msg, line)
                chans = tuple(self._next("a channel name") for _ in range(int(count_tok)))
                for c in chans:
                    if c not in CHANNEL_NAMES:
                        raise BVHError(self.path, f"unknown channel {c!r} of joint {name!r}; "
                                       f"expected one of {', '.join(CHANNEL_NAMES)}", line)
                self.channels[j] = chans
            elif tok == "JOINT":
                self._joint(j)
            elif tok == "End":
                self._expect("Site")
                n_ends += 1
                e = self._add(f"{name}_End" + (str(n_ends) if n_ends > 1 else ""), j, True)
                self._expect("{")
                self._expect("OFFSET")
                self.offsets[e] = self._floats(3, f"the End Site OFFSET of {name!r}")
                self._expect("}")
            else:
                raise BVHError(self.path, f"expected OFFSET, CHANNELS, JOINT, End Site or '}}' "
                               f"in joint {name!r}, found {tok!r}", line)


def _header_value(line: str, key: str, path: str, number: int) -> str:
    head, _, value = line.partition(":")
    if " ".join(head.split()).lower() != key.lower() or not value.strip():
        raise BVHError(path, f"expected '{key}: <value>', found {line.strip()!r}", number)
    return value.strip()


def parse_bvh(path: str | os.PathLike) -> BVHData:
    """Read a BVH file into its skeleton and raw channel values; raises `BVHError`
    (a ValueError) naming the file and line for anything malformed."""
    path = Path(path)
    if not path.is_file():
        raise BVHFileNotFoundError(path, "file not found (expected a .bvh motion capture file)")
    lines = path.read_text(errors="replace").splitlines()
    motion_at = next((i for i, ln in enumerate(lines) if ln.strip() == "MOTION"), None)
    if motion_at is None:
        raise BVHError(path, "no MOTION section (expected a line 'MOTION' after the HIERARCHY)")
    skeleton = _HierarchyParser(lines[:motion_at], str(path)).parse()

    body = [(i + 1, ln) for i, ln in enumerate(lines[motion_at + 1:], start=motion_at + 1)
            if ln.strip()]
    if len(body) < 2:
        raise BVHError(path, "MOTION section lacks 'Frames:' and 'Frame Time:' lines",
                       motion_at + 1)
    (n1, l1), (n2, l2) = body[0], body[1]
    try:
        n_frames = int(_header_value(l1, "Frames", str(path), n1))
        frame_time = float(_header_value(l2, "Frame Time", str(path), n2))
    except ValueError as err:
        if isinstance(err, BVHError):
            raise
        raise BVHError(path, f"bad MOTION header ({err})", n1) from None
    if n_frames <= 0 or not frame_time > 0:
        raise BVHError(path, f"expected Frames > 0 and Frame Time > 0, got {n_frames}, "
                       f"{frame_time}", n1)
    data = body[2:]
    if len(data) < n_frames:
        last = data[-1][0] if data else n2
        raise BVHError(path, f"truncated MOTION section: header says {n_frames} frames, found "
                       f"{len(data)} data lines (file ends after line {last})", last)
    if len(data) > n_frames:
        raise BVHError(path, f"header says {n_frames} frames but there are {len(data)} data "
                       "lines", data[n_frames][0])
    n_chan = skeleton.num_channels
    rows = [ln.split() for _, ln in data]
    for (number, _), row in zip(data, rows, strict=True):
        if len(row) != n_chan:
            raise BVHError(path, f"data line has {len(row)} values, expected {n_chan} (one per "
                           "channel of the HIERARCHY)", number)
    try:
        motion = np.array(rows, dtype=np.float64).reshape(n_frames, n_chan)
    except ValueError:
        for (number, _), row in zip(data, rows, strict=True):
            try:
                np.array(row, dtype=np.float64)
            except ValueError:
                raise BVHError(path, f"non-numeric value in data line: {row[:8]}",
                               number) from None
        raise
    return BVHData(skeleton, motion, frame_time, str(path))


def forward_kinematics(skeleton: BVHSkeleton, motion: np.ndarray) -> np.ndarray:
    """Global positions `(T, J, 3)` (file units) of every joint and End Site, from channel
    values `(T, C)`; vectorised over frames, one step per joint."""
    motion = np.asarray(motion, dtype=np.float64)
    n_frames, n_joints = len(motion), len(skeleton.names)
    pos = np.zeros((n_frames, n_joints, 3))
    rot = np.zeros((n_frames, n_joints, 3, 3))
    for j, (chans, sl) in enumerate(zip(skeleton.channels, skeleton.channel_slices(),
                                        strict=True)):
        values = motion[:, sl]
        local_t = np.broadcast_to(skeleton.offsets[j], (n_frames, 3)).copy()
        axes = ""
        rot_cols = []
        for k, c in enumerate(chans):
            if c.endswith("position"):
                local_t[:, "XYZ".index(c[0])] = values[:, k]
            else:
                axes += c[0]
                rot_cols.append(k)
        if axes:
            local_r = Rotation.from_euler(axes, values[:, rot_cols], degrees=True).as_matrix()
        else:
            local_r = np.broadcast_to(np.eye(3), (n_frames, 3, 3))
        p = skeleton.parents[j]
        if p < 0:
            pos[:, j], rot[:, j] = local_t, local_r
        else:
            pos[:, j] = pos[:, p] + np.einsum("tij,tj->ti", rot[:, p], local_t)
            rot[:, j] = rot[:, p] @ local_r
    return pos


def rest_positions(skeleton: BVHSkeleton) -> np.ndarray:
    """Positions `(J, 3)` of the rest pose (all offsets, no rotation, root at the origin)."""
    pos = np.zeros((len(skeleton.names), 3))
    for j, p in enumerate(skeleton.parents):
        pos[j] = skeleton.offsets[j] + (pos[p] if p >= 0 else 0.0)
    return pos


def load_bvh(
    path: str | os.PathLike,
    *,
    rig: str | os.PathLike | None = None,
    fps: float | None = None,
    start: int = 0,
    stop: int | None = None,
    drop_tpose: bool | None = None,
    unit_scale: float | None = None,
    floor: bool | None = None,
) -> Motion:
    """A BVH take as a `Motion` on the SMPL 22 joints: metres, z-up, lowest foot on z = 0.

    `rig`: a built-in rig table name (msq.io.retarget.builtin_rigs()) or a path to your own YAML;
    None detects it from the joint names. `fps` overrides the header's rate (which can be wrong).
    `start`/`stop` slice the frames left after a T-pose frame 0 is dropped (`drop_tpose`: None
    follows the rig table's `tpose_first_frame`). `unit_scale` (metres per file unit) overrides
    the rig's. `floor` puts the lowest foot joint of the whole take on z = 0 (None: the rig's
    `floor`, true except for the `smpl` files save_bvh writes, which keep their placement).
    """
    data = parse_bvh(path)
    try:
        table = resolve_rig(rig, data.skeleton.names, where=str(path))
    except RetargetError as err:
        raise BVHError(path, str(err).removeprefix(f"{path}: ")) from None
    sk = data.skeleton
    skeleton = BVHSkeleton(sk.names, sk.parents,
                           restore_offsets(sk.names, sk.offsets, table.restore_offsets),
                           sk.channels, sk.is_end)
    motion = data.motion
    if drop_tpose is None and table.tpose_first_frame == "auto":
        drop_tpose = looks_like_tpose(motion, skeleton.rotation_columns())
    elif drop_tpose is None:
        drop_tpose = bool(table.tpose_first_frame)
    if drop_tpose:
        if len(motion) < 2:
            raise BVHError(path, "cannot drop the T-pose frame of a one-frame take")
        motion = motion[1:]
    header_fps = 1.0 / data.frame_time
    if abs(header_fps - round(header_fps)) < 0.01:
        header_fps = float(round(header_fps))  # ".0083333" means 120
    extra = {"original_fps": header_fps, "fps_override": fps is not None,
             "dropped_tpose_frame": bool(drop_tpose),
             "restored_offsets": sorted(table.restore_offsets)}
    return to_motion(
        forward_kinematics(skeleton, motion), skeleton.names, rest_positions(skeleton),
        rig=table, fps=fps if fps is not None else header_fps, source=str(path),
        source_format="bvh", unit_scale=unit_scale, start=start, stop=stop, floor=floor,
        extra_meta=extra,
    )


# End Site stubs for the SMPL leaves (metres): only their direction and rough size matter
_END_SITE_LENGTH = {"head": 0.10, "l_wrist": 0.08, "r_wrist": 0.08, "l_foot": 0.05, "r_foot": 0.05}


def _hierarchy_lines(offsets_cm: np.ndarray) -> tuple[list[str], list[int]]:
    """The HIERARCHY text and the joints in the order it lists them (= the data columns)."""
    kids = {j: [c for c, p in enumerate(PARENTS) if p == j] for j in range(NUM_JOINTS)}
    lines: list[str] = []
    order: list[int] = []

    def emit(j: int, depth: int) -> None:
        order.append(j)
        pad = "\t" * depth
        if PARENTS[j] < 0:
            lines.append(f"ROOT {JOINT_NAMES[j]}")
            chans = "CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation"
        else:
            lines.append(f"{pad}JOINT {JOINT_NAMES[j]}")
            chans = "CHANNELS 3 Zrotation Yrotation Xrotation"
        ox, oy, oz = offsets_cm[j]
        lines.extend([f"{pad}{{", f"{pad}\tOFFSET {ox:.6f} {oy:.6f} {oz:.6f}", f"{pad}\t{chans}"])
        for c in kids[j]:
            emit(c, depth + 1)
        if not kids[j]:
            direction = offsets_cm[j] / max(np.linalg.norm(offsets_cm[j]), 1e-9)
            ex, ey, ez = direction * 100.0 * _END_SITE_LENGTH.get(JOINT_NAMES[j], 0.05)
            end_offset = f"{pad}\t\tOFFSET {ex:.6f} {ey:.6f} {ez:.6f}"
            lines.extend([f"{pad}\tEnd Site", f"{pad}\t{{", end_offset, f"{pad}\t}}"])
        lines.append(f"{pad}}}")

    emit(0, 0)
    return lines, order


def save_bvh(motion: Motion, path: str | os.PathLike) -> Path:
    """Write a 22-joint `Motion` as a BVH (SMPL joint names, y-up, centimetres) that Blender and
    `load_bvh` read back.

    Rest offsets come from the motion's own median bone lengths (msq.kinematics.fit_rest_offsets)
    and rotations from its joint positions by inverse kinematics; the root has 6 channels
    (Xposition Yposition Zposition Zrotation Yrotation Xrotation), every other joint 3, leaves
    (head, wrists, feet) an End Site. Written atomically (temporary file, then rename).
    """
    joints_yup = zup_to_yup(np.asarray(motion.joints, dtype=np.float64))  # (T, 22, 3) metres
    offsets = fit_rest_offsets(joints_yup)  # (22, 3)
    offsets[0] = 0.0
    quats = inverse_kinematics(joints_yup, offsets)  # (T, 22, 4) wxyz, local
    n_frames = len(joints_yup)
    flat = quats.reshape(-1, 4)[:, [1, 2, 3, 0]]  # scipy wants xyzw
    # intrinsic Z, Y, X: the channel order written below (R = Rz @ Ry @ Rx)
    euler = Rotation.from_quat(flat).as_euler("ZYX", degrees=True).reshape(n_frames, -1, 3)
    hierarchy, order = _hierarchy_lines(offsets * 100.0)
    data = np.concatenate([joints_yup[:, 0] * 100.0, euler[:, order].reshape(n_frames, -1)],
                          axis=1)  # (T, 3 + 66)

    path = Path(path)
    header = ["HIERARCHY", *hierarchy, "MOTION",
              f"Frames: {n_frames}", f"Frame Time: {1.0 / motion.fps:.8f}"]
    with atomic_path(path) as tmp, open(tmp, "w") as fh:
        fh.write("\n".join(header) + "\n")
        np.savetxt(fh, data, fmt="%.5f")
    return path
