"""The capsule body proxy: volume, exact signed distances (dense and sparse), surface samples and
the render mesh."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from hsi.scoring import body_proxy as body
from msq.skeleton import JOINT_INDEX, standing_height


@pytest.fixture(scope="module")
def tpose() -> np.ndarray:
    return body.tpose_joints()[None]  # (1, 22, 3)


def test_capsule_table():
    assert len(body.CAPSULES) == len(body.RADII) == 24
    bones = {(c.a, c.b) for c in body.CAPSULES if c.extend == 0 and c.a != c.b}
    assert len(bones) == 21  # every bone of the 22-joint skeleton once
    assert body.MAX_RADIUS == 0.13


def test_volume_of_an_adult(tpose):
    """65-75 litres (an adult of about 70 kg), counted on a 1 cm grid."""
    assert 1.6 < standing_height(tpose) < 1.75
    h = 0.01
    lo, hi = tpose[0].min(0) - 0.15, tpose[0].max(0) + 0.15
    axes = [np.arange(lo[i] + h / 2, hi[i], h) for i in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    inside = (body.signed_distance(tpose, grid, cutoff=0.0) > 0).sum()
    litres = inside * h**3 * 1000
    assert 65 < litres < 75, litres


def test_exact_values(tpose):
    j = tpose[0]
    pelvis, head = j[JOINT_INDEX["pelvis"]], j[JOINT_INDEX["head"]]
    pts = np.array([pelvis, head + [0, 0, 0.10], head + [0, 0, 0.25], [0.0, 3.0, 1.0]])
    sd = body.signed_distance(tpose, pts)
    # the pelvis lies on the lower-back axis (r 0.12); the skull top is on the head sphere; a
    # point 0.25 above the head joint is 0.15 outside; a far point: distance to the nearest skin
    far = np.min(body.capsule_distance(pts[3], *body.segments(tpose)) - body.RADII)
    np.testing.assert_allclose(sd[0], [0.12, 0.0, -0.15, -far], atol=1e-12)


def test_sparse_equals_dense(tpose):
    rng = np.random.default_rng(0)
    joints = np.concatenate([tpose, tpose + [0.3, 0.2, 0.0], tpose + [0, 0, -0.5]])
    pts = rng.uniform([-1, -1, -0.2], [1, 1, 1.9], size=(6000, 3))
    dense = body.signed_distance(joints, pts)
    assert dense.shape == (3, 6000)
    for cutoff in (0.0, 0.05, 0.3):
        sparse = body.signed_distance(joints, pts, cutoff=cutoff)
        near = dense > -cutoff
        np.testing.assert_allclose(sparse[near], dense[near], atol=1e-12)
        assert np.isneginf(sparse[~near]).all()
    # points just around the skin (where coverage gaps would show), in a bent pose
    bent = tpose.copy()
    bent[0, 18:] += [0.0, 0.25, -0.3]  # elbows and wrists forward and down
    surf, normal = body.surface_points(bent, 4000, seed=3)
    near_skin = (surf[0] + normal[0] * rng.uniform(-0.12, 0.2, (4000, 1)))
    dense_bent = body.signed_distance(bent, near_skin)
    for cutoff in (0.0, 0.05, 0.2):
        sparse = body.signed_distance(bent, near_skin, cutoff=cutoff)
        near = dense_bent > -cutoff
        np.testing.assert_allclose(sparse[near], dense_bent[near], atol=1e-12)
    # chunking does not change the values
    np.testing.assert_allclose(body.signed_distance(joints, pts, chunk=1000), dense, atol=1e-12)


def test_surface_points(tpose):
    joints = np.concatenate([tpose, tpose + [1.0, 0, 0]])
    p, n = body.surface_points(joints, 3000, seed=1)
    assert p.shape == n.shape == (2, 3000, 3)
    np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1.0, atol=1e-9)
    for t in range(2):
        sd = body.signed_distance(joints[t:t + 1], p[t])[0]
        assert np.abs(sd).max() < 1e-9  # on the union's outer surface
        out = body.signed_distance(joints[t:t + 1], p[t] + 0.005 * n[t])[0]
        assert np.median(out) == pytest.approx(-0.005, abs=1e-9)
    # the second frame is the first moved by 1 m; same seed, same samples
    p2, _ = body.surface_points(joints, 3000, seed=1)
    np.testing.assert_array_equal(p, p2)


def test_body_mesh(tpose):
    mesh = body.body_mesh(tpose[0])
    assert len(mesh.faces) > 10_000
    sd = body.signed_distance(tpose, mesh.vertices)[0]
    assert sd.min() > -1e-6 and sd.max() < 0.131  # on or inside the proxy
    np.testing.assert_allclose(mesh.bounds[1, 2], tpose[0, JOINT_INDEX["head"], 2] + 0.10,
                               atol=1e-3)


def _reference_body_mesh(joints_frame: np.ndarray, sections: int = 16) -> trimesh.Trimesh:
    """hsi.scoring.body_proxy.body_mesh as it was before vectorising: one trimesh capsule (or
    icosphere) per segment, each turned by align_vectors and moved onto it, then concatenated."""
    start, end = body.segments(np.asarray(joints_frame)[None])
    parts = []
    for a, b, r in zip(start[0], end[0], body.RADII, strict=True):
        axis = b - a
        length = float(np.linalg.norm(axis))
        if length < 1e-9:
            part = trimesh.creation.icosphere(subdivisions=2, radius=r)
            part.apply_translation(a)
        else:
            part = trimesh.creation.capsule(height=length, radius=r, count=[sections, sections])
            transform = trimesh.geometry.align_vectors([0, 0, 1], axis / length)
            transform[:3, 3] = (a + b) / 2
            part.apply_transform(transform)
        parts.append(part)
    return trimesh.util.concatenate(parts)


@pytest.mark.parametrize("sections", [3, 12, 16])
def test_body_mesh_matches_the_per_capsule_reference(tpose, sections):
    """Same vertices (to 1e-6 m; measured 4e-16), the very same faces, hence the same normals,
    in poses with bones along +z and -z and bones of zero length (meshed as spheres)."""
    rng = np.random.default_rng(sections)
    odd = tpose[0].copy()
    odd[JOINT_INDEX["l_knee"]] = odd[JOINT_INDEX["l_hip"]] - [0, 0, 0.4]      # thigh along -z
    odd[JOINT_INDEX["r_knee"]] = odd[JOINT_INDEX["r_hip"]] + [0, 0, 0.4]      # thigh along +z
    odd[JOINT_INDEX["l_wrist"]] = odd[JOINT_INDEX["l_elbow"]]  # forearm and hand: spheres
    odd[JOINT_INDEX["r_shoulder"]] = odd[JOINT_INDEX["r_collar"]]
    poses = [tpose[0], odd, *(tpose[0] + rng.normal(0, 0.1, (3, 22, 3)))]
    for joints in poses:
        got = body.body_mesh(joints, sections=sections)
        want = _reference_body_mesh(joints, sections)
        assert got.vertices.shape == want.vertices.shape
        np.testing.assert_array_equal(got.faces, want.faces)
        np.testing.assert_allclose(got.vertices, want.vertices, rtol=0, atol=1e-6)
        np.testing.assert_allclose(got.vertex_normals, want.vertex_normals, rtol=0, atol=1e-6)
    # the cached templates are not handed out: changing one mesh leaves the next one alone
    got.faces[:] = 0
    assert body.body_mesh(poses[-1], sections=sections).faces.max() > 0


def test_bad_shapes(tpose):
    with pytest.raises(ValueError, match=r"joints: expected shape \(T, 22, 3\)"):
        body.signed_distance(tpose[0], np.zeros((4, 3)))
    with pytest.raises(ValueError, match=r"points: expected shape \(N, 3\)"):
        body.signed_distance(tpose, np.zeros((4, 2)))
    with pytest.raises(ValueError, match="NaN or inf"):
        body.signed_distance(tpose * np.nan, np.zeros((4, 3)))
    with pytest.raises(ValueError, match="zero frames"):
        body.signed_distance(tpose[:0], np.zeros((4, 3)), cutoff=0.05)
    assert body.signed_distance(tpose, np.zeros((0, 3)), cutoff=0.05).shape == (1, 0)
    with pytest.raises(ValueError, match="cutoff"):
        body.near_pairs(tpose, np.zeros((4, 3)), cutoff=-1.0)
    with pytest.raises(ValueError, match="n_per_frame"):
        body.surface_points(tpose, 0)
