"""A body proxy built from joints alone: capsules along the bones of the SMPL 22-joint skeleton.

Sign convention (HUMANISE's, and DESIGN.md's "Scoring"): the body's signed distance is POSITIVE
INSIDE the body and NEGATIVE OUTSIDE; -0.03 means 3 cm away from the skin. (Scene SDFs in
`scenes.query` use the opposite, usual convention.)

The proxy is the union of the capsules below (radius r around a segment; a zero-length segment is
a sphere). Segments are bones parent -> child, plus two that extend past the last joints: the hands
(0.08 m beyond the wrist along the forearm) and the head (a sphere at the head joint, whose top
then sits 0.10 m above it, as `msq.skeleton.standing_height` assumes). The foot capsules ride one
radius above the ankle -> toe line: the project's motions put the sole on the foot joints (a
take's lowest foot joint is the floor, msq.io.load_bvh and HumanML3D), so a flat foot's proxy
touches the floor instead of sinking 4.5 cm into it. The radii were tuned so that the T-pose of
an adult 1.66 m tall (`tpose_joints()`) has a proxy volume of about 70 litres (adults have about
1 l/kg; tests/hsi/scoring/test_body_proxy.py checks 65-75 l on a 1 cm grid; the measured volume
is in README, "Scenes and scoring").

| capsule | from -> to | radius (m) |
|---|---|---|
| hips (l, r) | pelvis -> hip | 0.100 |
| lower back | pelvis -> spine1 | 0.120 |
| belly | spine1 -> spine2 | 0.125 |
| chest | spine2 -> spine3 | 0.130 |
| upper chest | spine3 -> neck | 0.110 |
| thigh (l, r) | hip -> knee | 0.080 |
| shank (l, r) | knee -> ankle | 0.055 |
| foot (l, r) | ankle -> foot (toe base), raised 0.045 | 0.045 |
| collar (l, r) | spine3 -> collar | 0.070 |
| shoulder (l, r) | collar -> shoulder | 0.060 |
| upper arm (l, r) | shoulder -> elbow | 0.050 |
| forearm (l, r) | elbow -> wrist | 0.040 |
| hand (l, r) | wrist -> 0.08 m beyond it | 0.040 |
| neck | neck -> head | 0.060 |
| head | sphere at the head joint | 0.100 |

Distances are exact for points outside the proxy (the distance to a union is the smallest distance
to its parts) and their sign is exact everywhere; inside, the value is the depth within the
deepest single capsule, a lower bound of the depth into the union.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from msq.skeleton import JOINT_INDEX as J


class Capsule(NamedTuple):
    """Segment joints[a] -> joints[b] with `radius`; with `extend` > 0 the segment is instead
    joints[b] -> joints[b] + extend * unit(joints[b] - joints[a]); `lift` raises both ends by
    that much along +z."""

    name: str
    a: int
    b: int
    radius: float
    extend: float = 0.0
    lift: float = 0.0


CAPSULES: tuple[Capsule, ...] = (
    Capsule("l_hip", J["pelvis"], J["l_hip"], 0.100),
    Capsule("r_hip", J["pelvis"], J["r_hip"], 0.100),
    Capsule("lower_back", J["pelvis"], J["spine1"], 0.120),
    Capsule("belly", J["spine1"], J["spine2"], 0.125),
    Capsule("chest", J["spine2"], J["spine3"], 0.130),
    Capsule("upper_chest", J["spine3"], J["neck"], 0.110),
    Capsule("l_thigh", J["l_hip"], J["l_knee"], 0.080),
    Capsule("r_thigh", J["r_hip"], J["r_knee"], 0.080),
    Capsule("l_shank", J["l_knee"], J["l_ankle"], 0.055),
    Capsule("r_shank", J["r_knee"], J["r_ankle"], 0.055),
    Capsule("l_foot", J["l_ankle"], J["l_foot"], 0.045, lift=0.045),
    Capsule("r_foot", J["r_ankle"], J["r_foot"], 0.045, lift=0.045),
    Capsule("l_collar", J["spine3"], J["l_collar"], 0.070),
    Capsule("r_collar", J["spine3"], J["r_collar"], 0.070),
    Capsule("l_shoulder", J["l_collar"], J["l_shoulder"], 0.060),
    Capsule("r_shoulder", J["r_collar"], J["r_shoulder"], 0.060),
    Capsule("l_upper_arm", J["l_shoulder"], J["l_elbow"], 0.050),
    Capsule("r_upper_arm", J["r_shoulder"], J["r_elbow"], 0.050),
    Capsule("l_forearm", J["l_elbow"], J["l_wrist"], 0.040),
    Capsule("r_forearm", J["r_elbow"], J["r_wrist"], 0.040),
    Capsule("l_hand", J["l_elbow"], J["l_wrist"], 0.040, extend=0.08),
    Capsule("r_hand", J["r_elbow"], J["r_wrist"], 0.040, extend=0.08),
    Capsule("neck", J["neck"], J["head"], 0.060),
    Capsule("head", J["head"], J["head"], 0.100),
)
RADII = np.array([c.radius for c in CAPSULES])
_LIFT = np.array([c.lift for c in CAPSULES])
MAX_RADIUS = float(RADII.max())

# SMPL-neutral-like T-pose (metres, z-up, facing +y, lowest foot joint on z = 0), 1.66 m tall
_TPOSE = np.array([
    [0.000, 0.00, 0.96], [0.060, 0.01, 0.87], [-0.060, 0.01, 0.87], [0.000, -0.02, 1.08],
    [0.100, 0.01, 0.49], [-0.100, 0.00, 0.49], [0.000, 0.00, 1.22], [0.090, -0.02, 0.06],
    [-0.090, -0.02, 0.06], [0.000, 0.00, 1.28], [0.120, 0.11, 0.00], [-0.120, 0.11, 0.00],
    [0.000, -0.01, 1.49], [0.075, 0.01, 1.40], [-0.075, 0.01, 1.40], [0.000, 0.04, 1.56],
    [0.175, -0.02, 1.43], [-0.175, -0.02, 1.43], [0.435, -0.04, 1.42], [-0.435, -0.04, 1.42],
    [0.685, -0.04, 1.43], [-0.685, -0.04, 1.43],
])  # fmt: skip
# facing +y with z up, the body's left is -x: the table above lists +x first, so mirror it
_TPOSE[:, 0] *= -1.0


def tpose_joints() -> np.ndarray:
    """`(22, 3)` joints of a standing adult in a T-pose (arms out along x, facing +y)."""
    return _TPOSE.copy()


def check_joints(joints: np.ndarray) -> np.ndarray:
    """`joints` as float64 `(T, 22, 3)`, or a ValueError naming the problem."""
    joints = np.asarray(joints, dtype=np.float64)
    if joints.ndim != 3 or joints.shape[1:] != (22, 3):
        raise ValueError(f"joints: expected shape (T, 22, 3) in SMPL order, got {joints.shape}")
    if len(joints) == 0:
        raise ValueError("joints: zero frames")
    if not np.isfinite(joints).all():
        raise ValueError("joints: contain NaN or inf")
    return joints


def check_points(points: np.ndarray, name: str = "points") -> np.ndarray:
    """`points` as float64 `(N, 3)`, or a ValueError naming the problem."""
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"{name}: expected shape (N, 3), got {points.shape}")
    if not np.isfinite(points).all():
        raise ValueError(f"{name}: contain NaN or inf")
    return points


def segments(joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Capsule end points `(T, K, 3)` and `(T, K, 3)` of joints `(T, 22, 3)`, K = len(CAPSULES);
    the radii are `RADII` `(K,)`."""
    joints = check_joints(joints)
    a_idx = np.array([c.a for c in CAPSULES])
    b_idx = np.array([c.b for c in CAPSULES])
    ext = np.array([c.extend for c in CAPSULES])
    start, end = joints[:, a_idx], joints[:, b_idx]
    ex = ext > 0
    if ex.any():
        bone = end[:, ex] - start[:, ex]
        length = np.linalg.norm(bone, axis=-1, keepdims=True)
        unit = np.divide(bone, length, out=np.zeros_like(bone), where=length > 0)
        start[:, ex] = end[:, ex]
        end[:, ex] = end[:, ex] + unit * ext[ex, None]
    start[..., 2] += _LIFT
    end[..., 2] += _LIFT
    return start, end


def capsule_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance `(...)` from points `p` `(..., 3)` to segments a-b `(..., 3)` (broadcast)."""
    # per-coordinate arithmetic: reductions over a length-3 last axis are slow in NumPy
    ax, ay, az = np.moveaxis(b - a, -1, 0)
    px, py, pz = np.moveaxis(p - a, -1, 0)
    denom = ax * ax + ay * ay + az * az
    t = (px * ax + py * ay + pz * az) / np.where(denom > 0, denom, 1.0)
    np.clip(t, 0.0, 1.0, out=t)
    x, y, z = px - t * ax, py - t * ay, pz - t * az
    return np.sqrt(x * x + y * y + z * z)


def signed_distance(joints: np.ndarray, points: np.ndarray, cutoff: float | None = None,
                    chunk: int = 1 << 21) -> np.ndarray:
    """Signed distance `(T, N)` from scene points `(N, 3)` to the body of each frame of joints
    `(T, 22, 3)`: positive inside the body, negative outside (module docstring).

    `cutoff=None` computes every value (dense, in blocks of about `chunk` frame-point-capsule
    triples, so each temporary stays near 24 * chunk bytes). With `cutoff=c`, only points
    within c metres of the skin are evaluated (found with a k-d tree around each capsule); the
    values there are identical to the dense ones and every other entry is -inf. Scoring needs no
    more than that and it is far faster."""
    joints, points = check_joints(joints), check_points(points)
    if cutoff is not None:
        frame, point, sd = near_pairs(joints, points, cutoff)
        out = np.full(len(joints) * len(points), -np.inf)
        np.maximum.at(out, frame * len(points) + point, sd)
        return out.reshape(len(joints), len(points))
    start, end = segments(joints)
    n_frames, n_points, n_caps = len(joints), len(points), len(RADII)
    out = np.empty((n_frames, n_points))
    # blocks of frames x points with about `chunk` (frame, point, capsule) triples each
    p_step = int(np.clip(chunk // n_caps, 1, max(n_points, 1)))
    t_step = max(1, chunk // (n_caps * p_step))
    pts = points.T[:, None, None]                             # (3, 1, 1, N)
    for t0 in range(0, n_frames, t_step):
        a = np.moveaxis(start[t0:t0 + t_step], -1, 0)[..., None]   # (3, t, K, 1)
        b = np.moveaxis(end[t0:t0 + t_step], -1, 0)[..., None]
        for p0 in range(0, n_points, p_step):
            d = _distance_soa(pts[..., p0:p0 + p_step], a, b)      # (t, K, p)
            out[t0:t0 + t_step, p0:p0 + p_step] = (RADII[:, None] - d).max(axis=1)
    return out


def _node_tables() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Static tables of `near_pairs`. Nodes: the 22 joints, then capsule ends that are not a
    joint (hand tips, the lifted feet), first the starts, then the ends. Groups of samples: node
    n (its ball serves every capsule ending there), then "interior of capsule k". Returns
    (private starts (S,), private ends (E,), group start offsets (G + 1,), capsule lists)."""
    own_start = [k for k, c in enumerate(CAPSULES) if c.lift > 0]
    own_end = [k for k, c in enumerate(CAPSULES) if c.lift > 0 or c.extend > 0]
    ends = []
    for k, c in enumerate(CAPSULES):
        first = 22 + own_start.index(k) if k in own_start else (c.b if c.extend > 0 else c.a)
        last = 22 + len(own_start) + own_end.index(k) if k in own_end else c.b
        ends.append((first, last))
    n_nodes = 22 + len(own_start) + len(own_end)
    groups = [sorted({k for k, e in enumerate(ends) if n in e}) for n in range(n_nodes)]
    groups += [[k] for k in range(len(CAPSULES))]
    offsets = np.cumsum([0] + [len(g) for g in groups])
    return (np.array(own_start, np.int64), np.array(own_end, np.int64), offsets,
            np.concatenate(groups).astype(np.int64))


_OWN_START, _OWN_END, _GROUP_OFFSETS, _GROUP_CAPSULES = _node_tables()
_N_NODES = 22 + len(_OWN_START) + len(_OWN_END)
_BALL_FACTOR = 1.1   # ball radius / reach: larger means fewer interior samples, bigger balls
_BALL_STEP = 0.02    # ball radii are rounded up to multiples of this (fewer tree queries)


def near_pairs(joints: np.ndarray, points: np.ndarray, cutoff: float,
               tree: cKDTree | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every (frame, point, capsule) with signed distance > -cutoff, as three arrays `(M,)`:
    frame index, point index and the capsule's signed distance r - d (a (frame, point) pair can
    appear once per nearby capsule, or more; its body signed distance is the largest). `tree` is
    an optional prebuilt `cKDTree(points)`.

    How: balls are centred on every capsule end (joints, hand tips, lifted feet) and on points
    inside each segment,
    spaced at most s = 2 sqrt(R^2 - (r + cutoff)^2) along it, where the ball radius R exceeds the
    reach r + cutoff of every capsule the ball serves. A point within
    r + cutoff of a segment is then within R of a ball centre: of the end joint when its closest
    segment point is an end, else by Pythagoras (the offset to the closest point is
    perpendicular to the segment). One tree-tree query (`sparse_distance_matrix`) finds all
    point-ball pairs, and only those get the exact distance to the capsules of the ball."""
    joints, points = check_joints(joints), check_points(points)
    if not cutoff >= 0:
        raise ValueError(f"cutoff must be >= 0 metres, got {cutoff}")
    empty = np.zeros(0, np.int64)
    if len(points) == 0:
        return empty, empty, np.zeros(0)
    start, end = segments(joints)
    n_frames, n_caps = start.shape[:2]
    reach = RADII + cutoff                                   # (K,)
    # ball radius per sample group: a little more than the largest reach it serves, rounded up
    # to a few levels (one tree query per level; small balls where the capsules are thin)
    group_reach = np.maximum.reduceat(reach[_GROUP_CAPSULES], _GROUP_OFFSETS[:-1])
    group_ball = _BALL_STEP * np.ceil(_BALL_FACTOR * group_reach / _BALL_STEP)
    inner_ball = group_ball[_N_NODES:]                       # (K,) interior samples' balls
    spacing = 2.0 * np.sqrt(inner_ball**2 - reach**2)        # (K,) all > 0
    # samples 1: the nodes of every frame
    nodes = np.concatenate([joints, start[:, _OWN_START], end[:, _OWN_END]], axis=1)
    nodes = nodes.reshape(-1, 3)
    # samples 2: interior points a + (i / n)(b - a), i = 1 .. n - 1, n = ceil(length / spacing)
    pieces = np.ceil(np.linalg.norm(end - start, axis=-1) / spacing).astype(np.int64).ravel()
    inner = np.maximum(pieces - 1, 0)
    cap = np.repeat(np.arange(n_frames * n_caps), inner)    # -> flat (frame, capsule)
    step = np.arange(len(cap)) - (np.cumsum(inner) - inner)[cap] + 1
    a, b = start.reshape(-1, 3), end.reshape(-1, 3)
    inside = a[cap] + (step / pieces[cap])[:, None] * (b[cap] - a[cap])
    samples = np.concatenate([nodes, inside])
    group = np.concatenate([np.tile(np.arange(_N_NODES), n_frames), _N_NODES + cap % n_caps])
    frame = np.concatenate([np.repeat(np.arange(n_frames), _N_NODES), cap // n_caps])
    # unbalanced, uncompacted trees build about 2x faster and query as fast at these sizes
    fast = {"balanced_tree": False, "compact_nodes": False}
    tree = cKDTree(points, **fast) if tree is None else tree
    ball = group_ball[group]
    hits_i, hits_j = [], []
    for radius in np.unique(ball):
        sel = np.flatnonzero(ball == radius)
        found = cKDTree(samples[sel], **fast).sparse_distance_matrix(
            tree, radius, output_type="ndarray")
        hits_i.append(sel[found["i"]])
        hits_j.append(found["j"])
    si, pj = np.concatenate(hits_i), np.concatenate(hits_j).astype(np.int64)
    # expand each (ball, point) pair to the capsules of the ball's group
    g = group[si]
    degree = _GROUP_OFFSETS[g + 1] - _GROUP_OFFSETS[g]
    rep = np.repeat(np.arange(len(g)), degree)
    offset = np.arange(len(rep)) - np.repeat(np.cumsum(degree) - degree, degree)
    capsule = _GROUP_CAPSULES[_GROUP_OFFSETS[g[rep]] + offset]
    frame, point = frame[si[rep]], pj[rep]
    flat = frame * n_caps + capsule
    # coordinate-major copies make the gathers and the arithmetic contiguous
    sd = RADII[capsule] - _distance_soa(points.T[:, point], a.T[:, flat], b.T[:, flat])
    keep = sd > -cutoff
    return frame[keep], point[keep], sd[keep]


def _distance_soa(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """`capsule_distance` for coordinate-major points and segments, each `(3, M)`."""
    ax, ay, az = b - a
    px, py, pz = p - a
    denom = ax * ax + ay * ay + az * az
    t = (px * ax + py * ay + pz * az) / np.where(denom > 0, denom, 1.0)
    np.clip(t, 0.0, 1.0, out=t)
    x, y, z = px - t * ax, py - t * ay, pz - t * az
    return np.sqrt(x * x + y * y + z * z)


def surface_points(joints: np.ndarray, n_per_frame: int, seed: int = 0, block: int = 8,
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Points `(T, n, 3)` uniform over the proxy's outer surface per frame, with outward unit
    normals `(T, n, 3)`: candidates uniform over each capsule's surface (area-weighted), minus
    those inside another capsule. Works on `block` frames at a time to bound memory."""
    joints = check_joints(joints)
    if n_per_frame <= 0:
        raise ValueError(f"n_per_frame must be positive, got {n_per_frame}")
    rng = np.random.default_rng(seed)
    start, end = segments(joints)
    out_p = np.zeros((len(joints), n_per_frame, 3))
    out_n = np.zeros((len(joints), n_per_frame, 3))
    filled = np.zeros(len(joints), dtype=np.int64)
    for t0 in range(0, len(joints), block):
        while (filled[t0:t0 + block] < n_per_frame).any():
            todo = t0 + np.flatnonzero(filled[t0:t0 + block] < n_per_frame)
            # about half the candidates lie on the union's surface (the rest inside others)
            p, n = _capsule_surface_samples(start[todo], end[todo], 3 * n_per_frame, rng)
            for row, t in enumerate(todo):
                a, b = start[t].T[:, :, None], end[t].T[:, :, None]          # (3, K, 1)
                sd = (RADII[:, None] - _distance_soa(p[row].T[:, None], a, b)).max(axis=0)
                take = np.flatnonzero(sd <= 1e-9)[: n_per_frame - filled[t]]
                out_p[t, filled[t]:filled[t] + len(take)] = p[row, take]
                out_n[t, filled[t]:filled[t] + len(take)] = n[row, take]
                filled[t] += len(take)
    return out_p, out_n


def _capsule_surface_samples(a: np.ndarray, b: np.ndarray, m: int, rng: np.random.Generator,
                             ) -> tuple[np.ndarray, np.ndarray]:
    """`m` points `(F, m, 3)` and normals, uniform over the summed surface of the capsules
    a-b `(F, K, 3)` of each of F frames (side 2 pi r L, plus the two caps, 4 pi r^2)."""
    axis = b - a
    length = np.linalg.norm(axis, axis=-1)                   # (F, K)
    area = 2 * np.pi * RADII * length + 4 * np.pi * RADII**2
    cdf = np.cumsum(area, axis=1)
    u = rng.random((len(a), m)) * cdf[:, -1:]
    k = np.minimum((u[..., None] > cdf[:, None]).sum(-1), len(RADII) - 1)   # (F, m)
    rows = np.arange(len(a))[:, None]
    r, ka, kb, kl = RADII[k], a[rows, k], b[rows, k], length[rows, k]
    direction = rng.normal(size=(len(a), m, 3))
    direction /= np.linalg.norm(direction, axis=-1, keepdims=True)
    unit = np.divide(kb - ka, kl[..., None], out=np.zeros_like(ka), where=kl[..., None] > 0)
    on_side = rng.random((len(a), m)) * (kl + 2 * r) < kl    # side area / capsule area
    along = np.einsum("fmi,fmi->fm", direction, unit)
    radial = direction - along[..., None] * unit
    radial /= np.maximum(np.linalg.norm(radial, axis=-1, keepdims=True), 1e-12)
    side_p = ka + rng.random((len(a), m))[..., None] * (kb - ka) + r[..., None] * radial
    cap_centre = np.where((along >= 0)[..., None], kb, ka)
    cap_p = cap_centre + r[..., None] * direction
    points = np.where(on_side[..., None], side_p, cap_p)
    normals = np.where(on_side[..., None], radial, direction)
    return points, normals


@functools.lru_cache(maxsize=16)
def _mesh_templates(sections: int) -> tuple[np.ndarray, ...]:
    """Unit parts of `body_mesh`: `trimesh.creation.capsule(count=[sections, sections])` (axis
    z, centred on the origin) as offsets `(V, 3)` from the centre of each vertex's hemisphere and
    that centre's place along the axis `(V,)` (-0.5 or +0.5 of the length), so a capsule of
    radius r and length L has vertices r * offsets + L * place * z; its faces; and the vertices
    and faces of a radius-1 `trimesh.creation.icosphere(subdivisions=2)`."""
    capsule = trimesh.creation.capsule(height=2.0, radius=1.0, count=[sections, sections])
    offsets = np.array(capsule.vertices)
    place = np.sign(offsets[:, 2]) / 2   # every |z| >= 1 here: the sign tells the hemisphere
    offsets[:, 2] -= 2.0 * place
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
    return (offsets, place, np.array(capsule.faces, np.int64), np.array(sphere.vertices),
            np.array(sphere.faces, np.int64))


@functools.lru_cache(maxsize=64)
def _mesh_layout(sections: int, spheres: tuple[bool, ...]) -> tuple[np.ndarray, int, np.ndarray]:
    """First vertex of each part `(K,)`, the vertex count and the faces `(F, 3)` of the whole
    mesh when part k is a sphere where `spheres[k]`, else a capsule of `sections` sections."""
    _, _, cap_faces, ball_vertices, ball_faces = templates = _mesh_templates(sections)
    counts = np.where(spheres, len(ball_vertices), len(templates[0]))
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    faces = [(ball_faces if s else cap_faces) + f for s, f in zip(spheres, first, strict=True)]
    return first, int(counts.sum()), np.concatenate(faces)


def _align_z(units: np.ndarray) -> np.ndarray:
    """Rotations `(N, 3, 3)` taking +z to each unit vector `(N, 3)`: the very matrices of
    `trimesh.geometry.align_vectors([0, 0, 1], u)` (the same SVDs, batched), so each capsule
    lands where trimesh puts it, its turn about its own axis included."""
    bases = np.linalg.svd(np.concatenate([[[0.0, 0.0, 1.0]], units])[..., None])[0]
    bases[..., :, -1] *= np.where(np.linalg.det(bases) < 0, -1.0, 1.0)[..., None]
    return bases[1:] @ bases[0].T


def body_mesh(joints_frame: np.ndarray, sections: int = 16) -> trimesh.Trimesh:
    """The proxy of one frame `(22, 3)` as a triangle mesh: the capsules concatenated (not a
    boolean union; good for rendering, not for inside tests). Part k is capsule k of `CAPSULES`
    as `trimesh.creation.capsule(count=[sections, sections])` (an odd count is rounded up, as
    trimesh does) turned by `trimesh.geometry.align_vectors` onto the segment, or where the
    segment is shorter than 1e-9 m (the head) a subdivision-2 icosphere; built in one NumPy
    pass from cached unit parts. (One difference: a capsule shorter than about 1e-6 m keeps
    the zero-area triangles of its side, and below 1e-8 m both equator rings, which trimesh
    drops or merges: the same surface, with up to `sections` more vertices and twice as many
    more faces.)"""
    start, end = (x[0] for x in segments(np.asarray(joints_frame)[None]))
    axis = end - start
    length = np.linalg.norm(axis, axis=-1)
    sphere = length < 1e-9
    first, n_vertices, faces = _mesh_layout(int(sections), tuple(sphere.tolist()))
    offsets, place, _, ball, _ = _mesh_templates(int(sections))
    vertices = np.empty((n_vertices, 3))
    cap = np.flatnonzero(~sphere)
    local = RADII[cap, None, None] * offsets                      # (C, V, 3)
    local[..., 2] += length[cap, None] * place
    turn = _align_z(axis[cap] / length[cap, None]).transpose(0, 2, 1)
    vertices[first[cap, None] + np.arange(len(offsets))] = \
        local @ turn + ((start[cap] + end[cap]) / 2)[:, None]
    balls = np.flatnonzero(sphere)
    vertices[first[balls, None] + np.arange(len(ball))] = RADII[balls, None, None] * ball + \
        start[balls, None]
    return trimesh.Trimesh(vertices, faces.copy(), process=False)
