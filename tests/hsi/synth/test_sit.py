"""Sitting down and standing up: quality, seat geometry, planted feet, variants, determinism."""

from __future__ import annotations

import numpy as np
import pytest

from hsi.synth.parametric_body import BodyShape
from hsi.synth.posing import to_support
from hsi.synth.quality import check_motion
from hsi.synth.realism import measure_sit_stand, trunk_pitch
from hsi.synth.segments import facing
from hsi.synth.sit import HIP_CLEARANCE, plan_sit, synth_sit_down, synth_stand_up
from scenes.approach import approach_pose, heading
from scenes.demo import demo_scene
from scenes.furniture import sample_params, support_surface

KINDS = ("chair", "armchair", "sofa", "stool", "bench", "toilet")


def _seat(kind: str, rng: np.random.Generator):
    params = sample_params(kind, rng)
    sup = [s for s in support_surface(kind, params) if s.action == "sit"][0]
    return sup, params.get("arm_height") if kind in ("armchair", "sofa") else None


@pytest.fixture(scope="module")
def sits():
    """(kind, support, plan, sit-down, stand-up) on every seat kind, two seeds each; the seats
    are placed at a random spot and yaw so nothing depends on the object frame."""
    out = []
    for seed in range(2):
        for kind in KINDS:
            rng = np.random.default_rng([seed, KINDS.index(kind)])
            raw, arm = _seat(kind, rng)
            sup = to_support(raw, xy=tuple(rng.uniform(-2, 2, 2)), yaw=float(rng.uniform(-3, 3)))
            shape = BodyShape.sample(rng)
            plan = plan_sit(sup, shape, rng, armrest_height=arm)
            out.append((kind, sup, plan, synth_sit_down(sup, shape, rng, plan=plan),
                        synth_stand_up(sup, shape, rng, plan=plan)))
    return out


def test_quality_on_every_motion(sits):
    for kind, _, plan, down, up in sits:
        for m in (down, up):
            q = check_motion(m.joints, m.fps, foot_heights=m.meta["foot_heights"],
                             require_contacts=True)
            assert q.passed, f"{kind} {m.meta['action']} ({plan.posture}, {plan.arms}): " \
                             f"{q.summary()}"
            assert m.fps == 30.0


def test_feet_planted_without_any_sliding(sits):
    for _, _, _, down, up in sits:
        for m in (down, up):
            feet = m.joints[:, [7, 8, 10, 11]].astype(np.float64)
            assert np.abs(feet - feet[0]).max() < 1e-4  # ankles and toes never move


def test_seated_pelvis_on_the_seat(sits):
    for kind, sup, _, down, _ in sits:
        j = down.joints[-1].astype(np.float64)
        above = j[0, 2] - sup.height
        assert 0.14 <= above <= 0.20, f"{kind}: pelvis {above:.3f} m above the seat"
        assert np.abs(j[[1, 2], 2].mean() - sup.height - HIP_CLEARANCE) < 0.005
        assert sup.contains(j[0, :2])[0], f"{kind}: pelvis off the seat rectangle"
        assert facing(down.joints[-1:])[0] @ sup.facing > 0.97  # looks the seat's way


def test_stand_up_is_its_own_motion_not_a_reversed_sit(sits):
    for kind, sup, plan, down, up in sits:
        d = measure_sit_stand(down.joints, 30.0, sup.height)
        r = measure_sit_stand(up.joints, 30.0, sup.height)
        assert np.isfinite(d.descent_s) and np.isnan(d.rise_s)
        assert np.isfinite(r.rise_s) and np.isnan(r.descent_s)
        assert abs(r.rise_s - d.descent_s) > 0.1, kind  # its own timing
        # momentum transfer: the trunk leans forward before the pelvis leaves the seat
        z = up.joints[:, 0, 2]
        lift = int(np.flatnonzero(z > z[0] + 0.02)[0])
        peak = int(np.argmax(trunk_pitch(up.joints)))
        assert peak <= lift + 3, f"{kind}: lean peaks at {peak}, seat-off at {lift}"
        assert trunk_pitch(up.joints[peak:peak + 1])[0] > plan.seated_lean + 4
        # and it ends standing upright in front of the seat
        assert up.joints[-1, 0, 2] > plan.seat_pelvis[2] + 0.2
        assert not sup.contains(up.joints[-1, [7, 8], :2]).any()


def test_turn_from_an_approach_pose():
    scene = demo_scene("demo:living_room")
    rec = scene.meta["objects"]["7"]["supports"][0]  # a dining chair
    xy, yaw = approach_pose(scene, 7, "sit")
    rng = np.random.default_rng(3)
    shape = BodyShape.sample(rng)
    m = synth_sit_down(rec, shape, rng, start_xy=xy, start_yaw=yaw)
    assert "turn" in m.meta["phases"] and m.meta["phases"]["lower"] > 10
    q = check_motion(m.joints, m.fps, foot_heights=m.meta["foot_heights"])
    assert q.passed, q.summary()
    assert np.linalg.norm(m.joints[0, [7, 8], :2].mean(0) - xy) < 0.02
    assert facing(m.joints[:1])[0] @ heading(yaw) > 0.97  # starts facing the seat
    assert facing(m.joints[-1:])[0] @ np.asarray(rec["facing"]) > 0.97  # ends facing away


def test_arm_variants():
    rng = np.random.default_rng(0)
    raw, _ = _seat("armchair", rng)
    shape = BodyShape.from_height(1.75)
    for arms in ("thighs", "armrests", "knees"):
        plan = plan_sit(raw, shape, rng, arms=arms, armrest_height=0.62,
                        posture="hunched" if arms == "knees" else "upright")
        j = synth_sit_down(raw, shape, rng, plan=plan).joints[-1].astype(np.float64)
        wrists = j[[20, 21]]
        if arms == "armrests":
            assert np.allclose(wrists[:, 2], 0.65, atol=0.03)
            assert np.all(np.abs(wrists[:, 0]) > raw.rect[2])  # beside the seat, on the arms
        else:
            knees = j[[4, 5]]
            near = np.linalg.norm(wrists - knees, axis=1)
            assert near.max() < (0.2 if arms == "knees" else 0.3)


def test_support_forms_agree():
    """The same seat as a furniture surface, a scene-meta record and a Support."""
    raw = support_surface("chair")[0]
    record = {"action": "sit", "height": raw.height, "facing": [0.0, 1.0],
              "corners": [[raw.rect[0], raw.rect[1]], [raw.rect[2], raw.rect[1]],
                          [raw.rect[2], raw.rect[3]], [raw.rect[0], raw.rect[3]]]}
    shape = BodyShape.from_height(1.7)
    plans = [plan_sit(s, shape, np.random.default_rng(1)) for s in (raw, record,
                                                                     to_support(raw))]
    for p in plans[1:]:
        assert np.allclose(p.seat_pelvis, plans[0].seat_pelvis, atol=1e-9)
        assert np.allclose(p.ankles, plans[0].ankles, atol=1e-9)


def test_seeded_and_paced():
    raw = support_surface("sofa")[0]
    shape = BodyShape.from_height(1.7)
    a = synth_sit_down(raw, shape, np.random.default_rng(5))
    b = synth_sit_down(raw, shape, np.random.default_rng(5))
    assert np.array_equal(a.joints, b.joints)
    slow = synth_sit_down(raw, shape, np.random.default_rng(5), pace=1.5)
    assert slow.meta["phases"]["contact"] > a.meta["phases"]["contact"] * 1.3


def test_too_high_seat_is_refused():
    rec = {"action": "sit", "height": 1.0, "rect": (-0.2, -0.2, 0.2, 0.2)}
    with pytest.raises(ValueError, match="too high"):
        plan_sit(rec, BodyShape.from_height(1.6), np.random.default_rng(0))
