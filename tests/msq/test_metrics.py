"""msq.metrics: MPJPE (mask or lengths, root-aligned, local) and the one foot-skating definition
(both figures, supports, the sole offset), on motions whose answers are known in closed form."""

from __future__ import annotations

import numpy as np
import pytest

from msq.metrics import FootSkating, airborne, foot_skating, mpjpe
from msq.skeleton import FEET, JOINT_INDEX

TOES = (JOINT_INDEX["l_foot"], JOINT_INDEX["r_foot"])


# ---- MPJPE -------------------------------------------------------------------------------------

def test_mpjpe_zero_and_known_offset() -> None:
    rng = np.random.default_rng(0)
    j = rng.normal(size=(10, 22, 3))
    assert mpjpe(j, j) == 0.0
    shifted = j + np.array([0.01, 0.0, 0.0])  # 1 cm everywhere
    assert mpjpe(shifted, j) == pytest.approx(10.0)
    assert mpjpe(shifted, j, root_aligned=True) == pytest.approx(0.0, abs=1e-9)


def test_mpjpe_mask_ignores_padding() -> None:
    j = np.zeros((2, 4, 22, 3))
    p = j.copy()
    p[:, 2:] += 1.0  # large error only on padded frames
    mask = np.array([[1, 1, 0, 0], [1, 1, 0, 0]], bool)
    assert mpjpe(p, j, mask) == 0.0
    assert np.isnan(mpjpe(p, j, np.zeros((2, 4), bool)))
    with pytest.raises(ValueError, match="shapes differ"):
        mpjpe(p[:, :3], j)
    with pytest.raises(ValueError, match=r"mask of shape \(4,\)"):
        mpjpe(p, j, mask[0])


def test_mpjpe_lengths_mask_padding() -> None:
    a = np.zeros((2, 5, 22, 3))
    b = a.copy()
    b[:, :, :, 0] = 0.01  # 10 mm everywhere on real frames
    b[0, 3:] = 5.0        # padding of motion 0: must not count
    assert mpjpe(b, a, lengths=[3, 5]) == pytest.approx(10.0)
    # the same figure through a mask: one definition, two ways to say which frames are real
    mask = np.array([[1, 1, 1, 0, 0], [1] * 5], bool)
    assert mpjpe(b, a, mask) == mpjpe(b, a, lengths=[3, 5])
    with pytest.raises(ValueError, match="lengths"):
        mpjpe(b, a, lengths=[3])
    with pytest.raises(ValueError, match="either mask or lengths"):
        mpjpe(b, a, mask, lengths=[3, 5])


def test_local_mpjpe_ignores_heading_drift_only(cmu_dir) -> None:
    """A real walk whose heading drifts (a growing yaw about the pelvis, as integrating a biased
    angular velocity gives) is wrong root-aligned but right in the body's own frame; a bent
    arm is wrong in both."""
    from msq.io import load_bvh

    j = load_bvh(cmu_dir / "131_01.bvh").resample(20).joints[:120].astype(np.float64)
    yaw = np.linspace(0.0, 0.5, len(j))[:, None]  # 0 -> 29 degrees over the window
    rel = j - j[:, :1]
    c, s = np.cos(yaw), np.sin(yaw)
    drift = np.stack([c * rel[..., 0] - s * rel[..., 1], s * rel[..., 0] + c * rel[..., 1],
                      rel[..., 2]], axis=-1) + j[:, :1]
    assert mpjpe(drift, j, root_aligned=True) > 30.0
    assert mpjpe(drift, j, local=True) == pytest.approx(0.0, abs=1e-6)
    bent = j.copy()
    bent[:, 20] += np.array([0.0, 0.0, 0.22])  # left wrist 22 cm up: 10 mm over 22 joints
    assert mpjpe(bent, j, local=True) == pytest.approx(10.0, rel=1e-6)


# ---- foot skating ------------------------------------------------------------------------------

def _feet_motion(slide_speed: float, toe_height: float, frames: int = 40,
                 fps: float = 20.0) -> np.ndarray:
    """Body well above the floor, the two toe joints at `toe_height` sliding along x."""
    j = np.zeros((frames, 22, 3))
    j[:, :, 2] = 1.0
    t = np.arange(frames) / fps
    for toe in TOES:
        j[:, toe, 2] = toe_height
        j[:, toe, 0] = slide_speed * t
    return j


def test_ratio_sliding_vs_planted() -> None:
    """GMD's ratio: planted -> 0, sliding on the floor -> ~1, in the air or slow -> 0."""
    assert foot_skating(_feet_motion(0.0, 0.02), 20.0).ratio == 0.0      # planted
    assert foot_skating(_feet_motion(1.0, 0.02), 20.0).ratio > 0.9       # sliding on the floor
    assert foot_skating(_feet_motion(1.0, 0.20), 20.0).ratio == 0.0      # moving in the air
    assert foot_skating(_feet_motion(0.3, 0.02), 20.0).ratio == 0.0      # under 0.5 m/s
    # half the frames sliding: the ratio follows (up to the averaging window's edges)
    half = _feet_motion(1.0, 0.02)
    half[20:, list(TOES), 0] = half[20, list(TOES), 0]
    assert 0.4 < foot_skating(half, 20.0).ratio < 0.55
    # the moving average: one fast step alone is not skating, with window=1 it is
    jolt = _feet_motion(0.0, 0.02)
    jolt[21:, TOES[0], 0] += 0.1                                          # 2 m/s for one step
    assert foot_skating(jolt, 20.0).ratio == 0.0
    assert foot_skating(jolt, 20.0, window=1).ratio == pytest.approx(1 / 39)


def test_speed_is_the_planted_joints_mean_speed() -> None:
    """The scene scorer's figure: exactly the sliding speed over the planted steps; steps in the
    air and joints off the floor do not count; nothing planted gives 0."""
    slide = _feet_motion(0.5, 0.02, fps=30.0)
    assert foot_skating(slide, 30.0).speed == pytest.approx(0.5, abs=1e-12)
    # 10 frames in the air in the middle: their steps are dropped, not averaged in as 0
    air = slide.copy()
    air[10:20, list(TOES), 2] = 0.3
    assert foot_skating(air, 30.0).speed == pytest.approx(0.5, abs=1e-12)
    assert foot_skating(slide + [0, 0, 0.3], 30.0) == FootSkating(0.0, 0.0)
    assert foot_skating(slide[:1], 30.0) == FootSkating(0.0, 0.0)          # no frame step


def test_support_heights_and_sole_offset() -> None:
    """Feet on a 0.45 m step are planted on it: the same figures as on the floor once the
    support is given, none without; `sole_offset` lowers the sole below the joints."""
    floor = _feet_motion(1.0, 0.02)
    raised = floor.copy()
    raised[:, list(TOES), 2] += 0.45
    on_floor = foot_skating(floor, 20.0)
    assert foot_skating(raised, 20.0) == FootSkating(0.0, 0.0)
    support = np.full((len(raised), len(FEET)), 0.45)
    assert foot_skating(raised, 20.0, support) == on_floor
    assert foot_skating(raised, 20.0, 0.45) == on_floor                  # one height for all
    high = floor.copy()
    high[:, list(TOES), 2] = 0.08                                        # joints 8 cm up
    assert foot_skating(high, 20.0).speed == 0.0
    assert foot_skating(high, 20.0, sole_offset=0.045).speed == pytest.approx(1.0)
    with pytest.raises(ValueError, match=r"support of shape \(3,\)"):
        foot_skating(floor, 20.0, np.zeros(3))


def test_both_figures_agree_with_their_former_definitions() -> None:
    """A random walk of the feet near the floor: `speed` is hsi's former scorer formula (every
    foot joint, planted at both ends) and `ratio` GMD's (here on the toes, which are the only
    joints planted)."""
    from scipy.ndimage import uniform_filter1d

    rng = np.random.default_rng(3)
    j = np.zeros((80, 22, 3))
    j[:, :, 2] = 1.0
    j[:, list(FEET)] = np.cumsum(rng.normal(scale=0.03, size=(80, 4, 3)), 0)
    j[:, list(FEET), 2] = np.abs(rng.normal(scale=0.04, size=(80, 4))) + [0.1, 0, 0.1, 0]
    fig = foot_skating(j, 20.0)
    feet = j[:, list(FEET)]
    planted = feet[..., 2] < 0.05
    both = planted[1:] & planted[:-1]
    speed = np.linalg.norm(np.diff(feet[..., :2], axis=0), axis=-1) * 20.0
    assert both.any() and fig.speed == float(speed[both].mean())
    toes = j[:, list(TOES)]
    vel = np.linalg.norm(np.diff(toes[..., :2], axis=0), axis=-1) * 20.0
    avg = uniform_filter1d(vel, size=5, axis=0, mode="constant")
    on = (toes[:-1, :, 2] < 0.05) & (toes[1:, :, 2] < 0.05)
    gmd = float((on & (vel > 0.5) & (avg > 0.5)).any(axis=1).mean())
    assert 0 < fig.ratio == gmd


def test_bad_input_is_named() -> None:
    with pytest.raises(ValueError, match=r"\(T, J, 3\)"):
        foot_skating(np.zeros((10, 21)), 20.0)
    with pytest.raises(ValueError, match="foot joints"):
        foot_skating(np.zeros((10, 5, 3)), 20.0)
    with pytest.raises(ValueError, match="fps must be > 0"):
        foot_skating(np.zeros((10, 22, 3)), 0.0)


def test_airborne_counts_frames_with_no_foot_down() -> None:
    joints = np.zeros((10, 22, 3))
    joints[:, :, 2] = 0.5
    joints[:, list(FEET), 2] = 0.01
    joints[3:6, list(FEET), 2] = 0.2            # a jump: three frames with every foot up
    joints[7, FEET[0], 2] = 0.3                 # one foot up is not airborne
    assert airborne(joints) == pytest.approx(0.3)
    assert airborne(joints, support=0.2) == pytest.approx(0.0)   # on a 0.2 m step: all down
    assert airborne(joints, sole_offset=-0.05) == pytest.approx(1.0)
