"""msq.foot_cleanup on real CMU takes: two-bone IK is exact, a real walk made to skate is
pinned back (skating within 1.5x of the take's own, bones and everything above the hips kept),
a real walk is barely touched, a motion off the ground is left alone and says so."""

from __future__ import annotations

import numpy as np
import pytest

from msq.foot_cleanup import (
    LEGS,
    FootCleanupConfig,
    clean_feet,
    clean_motion,
    cleanup_config,
    foot_contacts,
    tidy,
)
from msq.leg_ik import two_bone_ik
from msq.skeleton import bone_lengths

LEG_JOINTS = [4, 5, 7, 8, 10, 11]  # knees, ankles, toe bases: all the cleanup may move


@pytest.fixture(scope="module")
def walk(cmu_dir):
    from msq.io import load_bvh

    return load_bvh(cmu_dir / "131_01.bvh").resample(20).joints.astype(np.float64)


def slid(joints: np.ndarray, amplitude: float = 0.15, hz: float = 1.0) -> np.ndarray:
    """The whole body swayed sideways: the feet slide while planted, the poses are real."""
    out = joints.copy()
    t = np.arange(len(joints)) / 20.0
    out[..., 0] += amplitude * np.sin(2 * np.pi * hz * t)[:, None]
    return out


def test_two_bone_ik_reaches_and_keeps_lengths(walk):
    hip, knee, ankle = walk[:, 1], walk[:, 4], walk[:, 7]
    target = ankle + np.array([0.05, -0.03, 0.04])
    k2, a2, ok = two_bone_ik(hip, knee, ankle, target)
    assert ok.all()
    np.testing.assert_allclose(a2, target, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(k2 - hip, axis=-1),
                               np.linalg.norm(knee - hip, axis=-1), atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(a2 - k2, axis=-1),
                               np.linalg.norm(ankle - knee, axis=-1), atol=1e-9)
    # a 7 cm move of the ankle turns the thigh a little, never flips the knee
    u, v = knee - hip, k2 - hip
    cos = np.einsum("ij,ij->i", u, v) / np.linalg.norm(u, axis=-1) / np.linalg.norm(v, axis=-1)
    assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() < 25.0
    far = hip + (ankle - hip) * 3.0                    # beyond reach: the leg straightens
    _, a3, ok3 = two_bone_ik(hip, knee, ankle, far)
    assert not ok3.any()
    reach = np.linalg.norm(knee - hip, axis=-1) + np.linalg.norm(ankle - knee, axis=-1)
    np.testing.assert_allclose(np.linalg.norm(a3 - hip, axis=-1), reach, atol=1e-4)


def test_tidy_closes_gaps_and_drops_blips():
    m = np.array([1, 1, 0, 1, 1, 0, 0, 0, 1, 0, 0, 1, 1], bool)
    assert tidy(m, gap=1, shortest=3).astype(int).tolist() == [1, 1, 1, 1, 1, 0, 0, 0, 0, 0,
                                                               0, 0, 0]
    assert tidy(m, gap=2, shortest=3).astype(int).tolist() == [1, 1, 1, 1, 1, 0, 0, 0, 1, 1,
                                                               1, 1, 1]


def test_a_sliding_real_walk_is_pinned_back(walk):
    bad = slid(walk)
    out, rep = clean_feet(bad, 20.0)
    assert rep.skating_before["ratio"] > 0.3                       # the slide skates
    # within 1.5x of real motion's skating ratio (0.031, the task table's held-out Real row)
    assert rep.skating_after["ratio"] <= 1.5 * 0.031
    own = clean_feet(walk, 20.0)[1].skating_before["speed"]       # the take's own, 0.155 m/s
    assert rep.skating_after["speed"] < 1.5 * own < 0.5 * rep.skating_before["speed"]
    still = [j for j in range(22) if j not in LEG_JOINTS]
    np.testing.assert_array_equal(out[:, still], bad[:, still])   # hips and above untouched
    np.testing.assert_allclose(bone_lengths(out), bone_lengths(bad), atol=1e-9)
    assert 1.0 < rep.mean_change_mm < 30.0 and sum(rep.contacts) > 0


def test_a_real_walk_is_barely_touched(walk):
    out, rep = clean_feet(walk, 20.0)
    assert rep.mean_change_mm < 8.0   # 6.5 mm: its toes held through each stance (a styled walk)
    assert sum(rep.lifted_frames) < 0.05 * 2 * len(walk) and rep.max_lift_mm < 60.0
    assert rep.skating_after["ratio"] <= rep.skating_before["ratio"]
    contact = foot_contacts(walk, 20.0)
    assert 0.2 < contact[:, [1, 3]].mean() < 0.8     # toes planted part of each stride


def dragged(joints: np.ndarray, fps: float = 20.0) -> np.ndarray:
    """The walk put on the floor (the lowest foot joint of its lowest tenth of frames at z = 0;
    the BVH's own standing toes hover at 4-5 cm) with every swing foot pressed down to 1 cm
    (ankle and toe base alike, the leg re-solved): the feet drag along the ground between
    steps, what generated walks do."""
    out = on_floor(joints)
    for hip, knee, ankle, toe in LEGS:
        feet = out[:, [ankle, toe]]
        speed = np.linalg.norm(np.gradient(feet[..., :2], axis=0), axis=-1).max(axis=1) * fps
        t = np.flatnonzero(speed > 0.8)
        goal = out[t, ankle] + np.array([0.0, 0.0, 1.0]) * (0.01 - feet[t, :, 2].min(axis=1)
                                                             )[:, None]
        offset = out[t, toe] - out[t, ankle]
        out[t, knee], out[t, ankle], _ = two_bone_ik(out[t, hip], out[t, knee], out[t, ankle],
                                                     goal)
        out[t, toe] = out[t, ankle] + offset
    return out


def test_a_dragged_swing_is_lifted_and_the_body_stays_on_the_ground(walk):
    bad = dragged(walk)
    out, rep = clean_feet(bad, 20.0)
    plain = clean_feet(bad, 20.0, config=FootCleanupConfig(lift=False))[1]
    assert rep.skating_before["ratio"] > 0.3                       # the drag skates
    assert plain.skating_after["ratio"] > 0.3                      # pins cannot mend a swing
    assert rep.skating_after["ratio"] <= 1.5 * 0.031               # the lift does
    assert sum(rep.lifted_frames) > 0.1 * len(walk) and rep.max_lift_mm < 80.0
    # where the dragged walk had a foot on the ground, the cleaned one still has one
    feet = [f for leg in LEGS for f in leg[2:]]
    had = (bad[:, feet, 2] < 0.05).any(axis=1)
    assert (out[had][:, feet, 2] < 0.05).any(axis=1).all()
    # ... and not by a foot hovering just under 5 cm: one foot that was down is not raised
    kept = ((bad[:, feet, 2] < 0.05) & (np.abs(out[:, feet, 2] - bad[:, feet, 2]) < 1e-6))
    assert kept[had].any(axis=1).all()
    assert rep.airborne[1] <= rep.airborne[0] + 1e-9
    still = [j for j in range(22) if j not in LEG_JOINTS]
    np.testing.assert_array_equal(out[:, still], bad[:, still])
    # 1e-5 m: a leg near full stretch is solved within two_bone_ik's 1e-5 m reach margin
    np.testing.assert_allclose(bone_lengths(out), bone_lengths(bad), atol=1e-5)


def on_floor(joints: np.ndarray) -> np.ndarray:
    """The take with the lowest foot joint of its lowest tenth of frames at z = 0 (the BVH's
    own standing toes hover at 4-5 cm)."""
    out = joints.copy()
    out[..., 2] -= np.percentile(out[:, [j for leg in LEGS for j in leg[2:]], 2].min(axis=1), 10)
    return out


def test_replants_wait_for_the_other_foot_on_a_swaying_walk(walk):
    """The walk swayed 0.4 m sideways at 0.5 Hz: the feet must be re-planted often. Waiting
    for the other foot to stand lets each re-plant be lifted; splitting at once cannot."""
    bad = on_floor(walk)
    bad[..., 0] += 0.4 * np.sin(2 * np.pi * 0.5 * np.arange(len(bad)) / 20.0)[:, None]
    _, rep = clean_feet(bad, 20.0)
    _, now = clean_feet(bad, 20.0, config=FootCleanupConfig(max_wait_drift=0.3))  # no waiting
    assert rep.skating_before["ratio"] > 0.5
    assert rep.skating_after["ratio"] < 0.2 < 0.25 < now.skating_after["ratio"]    # 0.170, 0.303
    assert rep.airborne == [0.0, 0.0] and not rep.kept_source


def test_a_replant_steps_between_pins():
    from msq.foot_cleanup import pin_offsets

    xy = np.stack([np.linspace(0.0, 1.0, 41), np.zeros(41)], axis=1)
    contact = np.ones(41, bool)
    for hop, most in ((1, 1 / 3), (0, 1.0)):
        offset, weight = pin_offsets(xy, contact, 3, 0.21, hop)
        pinned = xy + offset
        jump = 0.225                             # two neighbouring pins are 9 frames apart
        step = np.linalg.norm(np.diff(pinned, axis=0), axis=1)
        assert (weight == 1.0).all() and step.max() == pytest.approx(most * jump, rel=0.05)


def test_the_guard_returns_a_motion_it_would_make_skate_more(walk):
    bad = on_floor(walk)[6:46]                   # found by a review: pinning raises its ratio
    out, rep = clean_feet(bad, 20.0, config=FootCleanupConfig(lift=False))
    assert rep.kept_source and "unchanged" in rep.note and not rep.changed
    np.testing.assert_array_equal(out, bad)
    assert rep.skating_after == rep.skating_before and rep.mean_change_mm == 0.0


def test_a_replant_waits_for_the_other_foot():
    from msq.foot_cleanup import pieces

    xy = np.stack([np.linspace(0.0, 1.0, 41), np.zeros(41)], axis=1)   # 2.5 cm per frame
    contact = np.ones(41, bool)
    assert [a for a, _ in pieces(xy, contact, 0.21)] == [0, 9, 18, 27, 36]
    stand = np.zeros(41, bool)
    stand[14:16] = stand[30:] = True              # the other foot stands only there
    assert [a for a, _ in pieces(xy, contact, 0.21, stand)] == [0, 14, 30, 39]


def test_smooth_lift_covers_the_need_and_stays_local():
    from msq.foot_lift import smooth_lift

    need = np.zeros(40)
    need[[10, 11, 25]] = [0.03, 0.05, 0.02]
    lift = smooth_lift(need, 3)
    assert (lift >= need - 1e-12).all()
    assert lift[:5].max() == 0.0 and lift[32:].max() == 0.0
    assert np.abs(np.diff(lift)).max() <= 0.05 / 3 + 1e-12        # rises over 3 frames
    ends = np.zeros(12)
    ends[[0, -1]] = 0.05                                          # a need at the first and last
    assert (smooth_lift(ends, 3) >= ends - 1e-12).all()


def test_support_heights_move_the_ground(walk):
    """The same walk on a 0.4 m platform, with the platform given as support, is cleaned the
    same way; without it the feet are 0.4 m above the floor and nothing is planted."""
    bad = slid(walk)
    up = bad + np.array([0.0, 0.0, 0.4])
    out, rep = clean_feet(up, 20.0, support=0.4)
    ref, _ = clean_feet(bad, 20.0)
    np.testing.assert_allclose(out - np.array([0.0, 0.0, 0.4]), ref, atol=1e-9)
    same, none = clean_feet(up, 20.0)
    assert sum(none.contact_frames) == 0 and "no ground contact" in none.note
    np.testing.assert_array_equal(same, up)


def test_clean_motion_reports_in_meta(walk):
    from msq.motion import Motion

    m = clean_motion(Motion(slid(walk).astype(np.float32), 20.0, text="a person walks"))
    rep = m.meta["foot_cleanup"]
    assert rep["skating_after"]["ratio"] < rep["skating_before"]["ratio"]
    assert m.joints.dtype == np.float32 and m.text == "a person walks"


def test_lock_root_removes_a_whole_body_slide(walk):
    bad = slid(walk)
    out, rep = clean_feet(bad, 20.0, config=FootCleanupConfig(lock_root=True))
    assert rep.root_shift_m > 0.05
    assert rep.skating_after["speed"] < 0.1 * rep.skating_before["speed"]


def test_bad_input_is_named():
    with pytest.raises(ValueError, match=r"must be \(T, 22, 3\)"):
        clean_feet(np.zeros((10, 21, 3)), 20.0)
    with pytest.raises(ValueError, match="NaN or inf"):
        clean_feet(np.full((10, 22, 3), np.nan), 20.0)
    with pytest.raises(ValueError, match="fps=0"):
        clean_feet(np.zeros((10, 22, 3)), 0)
    with pytest.raises(ValueError, match=r"support of shape \(3,\)"):
        clean_feet(np.zeros((10, 22, 3)), 20.0, support=np.zeros(3))
    with pytest.raises(ValueError, match="max_drift=0"):
        FootCleanupConfig(max_drift=0.0)
    with pytest.raises(ValueError, match="lift_speed=0"):
        FootCleanupConfig(lift_speed=0.0)
    with pytest.raises(ValueError, match="max_wait_drift=0.1.*>= max_drift"):
        FootCleanupConfig(max_wait_drift=0.1)
    with pytest.raises(ValueError, match="lift='true': expected true or false"):
        FootCleanupConfig(lift="true")
    assert cleanup_config(["blend_s=0.3"]).blend_s == 0.3
