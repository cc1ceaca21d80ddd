"""The room shell of a layout: wall boxes around the interior (a door splits its wall and leaves
a lintel) and a floor grid, as trimesh meshes in the room frame (z-up, metres, the interior
floor [-width/2, width/2] x [-depth/2, depth/2] at z = 0; walls "south" -y, "north" +y,
"west" -x, "east" +x). `scenes.layout` builds scenes with them."""

from __future__ import annotations

from typing import Protocol

import numpy as np
import trimesh

FLOOR_COLOR = (176, 142, 104)


class DoorLike(Protocol):
    wall: str
    offset: float
    width: float
    height: float


class RoomLike(Protocol):
    """What the shell needs of a room (`scenes.layout.Room`)."""

    width: float
    depth: float
    height: float
    wall_thickness: float
    door: DoorLike | None


def box(lo: tuple[float, ...], hi: tuple[float, ...]) -> trimesh.Trimesh:
    """An axis-aligned box from corner `lo` (3,) to corner `hi` (3,)."""
    m = trimesh.creation.box(extents=np.subtract(hi, lo))
    m.apply_translation(np.add(lo, hi) / 2)
    return m


def walls(room: RoomLike) -> list[trimesh.Trimesh]:
    """Wall boxes outside the interior; a door splits its wall and leaves a lintel above."""
    w, d, t, h = room.width / 2, room.depth / 2, room.wall_thickness, room.height
    spans = {"south": ((-w - t, w + t), (-d - t, -d)), "north": ((-w - t, w + t), (d, d + t)),
             "west": ((-w - t, -w), (-d, d)), "east": ((w, w + t), (-d, d))}
    out = []
    for name, (xs, ys) in spans.items():
        door = room.door if room.door and room.door.wall == name else None
        if door is None:
            out.append(box((xs[0], ys[0], 0.0), (xs[1], ys[1], h)))
            continue
        along = 0 if name in ("south", "north") else 1
        lo_hi = [xs, ys]
        a, b = lo_hi[along]
        gap = (door.offset - door.width / 2, door.offset + door.width / 2)
        for seg, z0 in (((a, gap[0]), 0.0), ((gap[1], b), 0.0), (gap, min(door.height, h))):
            if seg[1] - seg[0] > 1e-6 and h - z0 > 1e-6:
                span = list(lo_hi)
                span[along] = seg
                out.append(box((span[0][0], span[1][0], z0), (span[0][1], span[1][1], h)))
    return out


def floor(room: RoomLike) -> trimesh.Trimesh:
    """A grid of about 0.5 m cells at z = 0 under the room and its walls, facing up."""
    t = room.wall_thickness
    size = np.array([room.width + 2 * t, room.depth + 2 * t])
    n = np.maximum(np.ceil(size / 0.5).astype(int), 1)
    xs, ys = (np.linspace(-s / 2, s / 2, k + 1) for s, k in zip(size, n, strict=True))
    gx, gy = np.meshgrid(xs, ys)
    verts = np.c_[gx.ravel(), gy.ravel(), np.zeros(gx.size)]
    r, c = np.meshgrid(np.arange(n[1]), np.arange(n[0]), indexing="ij")
    v0 = (r * (n[0] + 1) + c).ravel()
    faces = np.vstack([np.c_[v0, v0 + 1, v0 + n[0] + 2], np.c_[v0, v0 + n[0] + 2, v0 + n[0] + 1]])
    shade = np.where(np.arange(len(verts)) // (n[0] + 1) % 2 == 0, 1.0, 0.93)  # plank rows
    colors = np.c_[np.outer(shade, FLOOR_COLOR).round(), np.full(len(verts), 255)]
    return trimesh.Trimesh(verts, faces, vertex_colors=colors.astype(np.uint8), process=False)
