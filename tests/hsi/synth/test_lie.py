"""Lying down on beds and sofas and getting up: quality, where the body lies, the rise."""

from __future__ import annotations

import numpy as np
import pytest

from hsi.synth.lie import BACK_CLEARANCE, plan_lie, synth_get_up, synth_lie_down
from hsi.synth.parametric_body import BodyShape
from hsi.synth.posing import to_support
from hsi.synth.quality import check_motion, foot_contacts
from hsi.synth.realism import trunk_pitch
from hsi.synth.segments import body_axis, facing
from scenes.furniture import sample_params, support_surface


def _surface(kind: str, rng: np.random.Generator, placed: bool = True):
    raw = [s for s in support_surface(kind, sample_params(kind, rng)) if s.action == "lie"][0]
    if not placed:
        return to_support(raw)
    return to_support(raw, xy=tuple(rng.uniform(-2, 2, 2)), yaw=float(rng.uniform(-3, 3)))


@pytest.fixture(scope="module")
def lies():
    """(kind, support, plan, lie-down, get-up): beds and sofas, three seeds each."""
    out = []
    for seed in range(3):
        for kind in ("bed", "sofa"):
            rng = np.random.default_rng([seed, 11 if kind == "bed" else 12])
            sup = _surface(kind, rng)
            shape = BodyShape.sample(rng)
            plan = plan_lie(sup, shape, rng)
            out.append((kind, sup, plan, synth_lie_down(sup, shape, rng, plan=plan),
                        synth_get_up(sup, shape, rng, plan=plan)))
    return out


def test_quality_on_every_motion(lies):
    for kind, _, plan, down, up in lies:
        for m in (down, up):
            q = check_motion(m.joints, m.fps, foot_heights=m.meta["foot_heights"],
                             require_contacts=True)
            assert q.passed, f"{kind} {m.meta['action']} (knees up {plan.knees_up}): " \
                             f"{q.summary()}"


def test_lying_body_on_the_surface(lies):
    for kind, sup, plan, down, _ in lies:
        j = down.joints[-1].astype(np.float64)
        for name, k in (("pelvis", 0), ("head", 15), ("neck", 12), ("spine2", 6)):
            assert sup.contains(j[k, :2], margin=-0.05)[0], f"{kind}: {name} off the surface"
        trunk = j[[0, 3, 6, 9, 12], 2] - sup.height
        assert trunk.min() >= BACK_CLEARANCE - 1e-3 and trunk.max() < 0.16, (kind, trunk)
        assert 0.05 < j[15, 2] - sup.height < 0.3  # the head rests (on a pillow)
        assert np.all(j[:, 2] >= sup.height - 1e-3), f"{kind}: a joint sinks into it"
        # along the long axis, the head at the head end
        long_axis = sup.axes[int(np.argmax(sup.half))]
        axis = body_axis(down.joints[-1:])[0]
        assert abs(axis @ long_axis) > 0.97
        ends = sup.centre + np.outer([-1, 1], long_axis) * sup.half.max()
        head_end = ends[int(np.argmax(ends @ plan.head_dir))]
        assert np.linalg.norm(j[15, :2] - head_end) < np.linalg.norm(j[0, :2] - head_end)
        assert np.linalg.norm(j[15, :2] - head_end) < 0.45
        if kind == "bed":  # a bed's head end is the headboard, against its facing
            assert plan.head_dir @ sup.facing < -0.99
        # the feet rest on the surface too (knees up on a short sofa)
        assert sup.contains(j[[7, 8], :2]).all() and np.all(j[[7, 8], 2] > sup.height)
        assert abs(trunk_pitch(down.joints[-1:])[0]) > 75


def test_get_up_rises_to_standing_in_front_of_the_edge(lies):
    for _, sup, plan, _, up in lies:
        end = up.joints[-1].astype(np.float64)
        assert end[0, 2] > plan.sit.stand_pelvis[2] - 0.03
        assert not sup.contains(end[[7, 8], :2]).any()
        assert facing(up.joints[-1:])[0] @ plan.sit.support.facing > 0.97
        assert np.allclose(end[[7, 8]], plan.sit.ankles, atol=1e-4)


def test_get_up_is_not_the_lie_down_reversed(lies):
    """Getting up, the legs lead (they swing off the edge while the trunk is still coming up,
    the log-roll way), the feet are planted before the pelvis leaves the edge, and the trunk
    raise takes about as long as 140_09's (1.03 s, 10-90 %)."""
    from hsi.synth.realism import measure_lie_rise

    for kind, sup, plan, down, up in lies:
        ankles = up.joints[:, [7, 8], :2].mean(axis=1).astype(np.float64)
        travel = np.linalg.norm(ankles - ankles[0], axis=1)
        feet_half = int(np.flatnonzero(travel >= 0.5 * travel[-1])[0])
        pitch = trunk_pitch(up.joints)
        trunk_half = int(np.flatnonzero(pitch >= 0.5 * (pitch[0] + plan.sit.seated_lean))[0])
        assert feet_half + 4 < trunk_half, (kind, feet_half, trunk_half)
        fh = up.meta["foot_heights"]
        planted = foot_contacts(up.joints, 30.0, fh).all(axis=1)
        seat_off = up.meta["phases"]["seat_off"]
        assert planted[seat_off - 10:].all()
        r = measure_lie_rise(up.joints, 30.0, sup.height)
        assert 0.7 < r.trunk_raise_s < 1.35, (kind, r.trunk_raise_s)
        assert len(up) != len(down)


def test_short_sofa_keeps_the_knees_up_and_head_end_option():
    rng = np.random.default_rng(4)
    sofa = _surface("sofa", rng, placed=False)
    shape = BodyShape.from_height(1.85)
    left = plan_lie(sofa, shape, rng, head_end="left")
    right = plan_lie(sofa, shape, rng, head_end="right")
    assert left.knees_up and right.knees_up
    assert left.head_dir @ sofa.axes[0] < -0.99 and right.head_dir @ sofa.axes[0] > 0.99


def test_bed_side_follows_the_start():
    rng = np.random.default_rng(2)
    bed = _surface("bed", rng, placed=False)
    shape = BodyShape.from_height(1.7)
    for side in (-1.0, 1.0):
        far = bed.centre + side * bed.axes[0] * 1.5
        plan = plan_lie(bed, shape, rng, start_xy=far)
        assert plan.sit.support.facing @ bed.axes[0] * side > 0.99
        start = plan.sit.ankles.mean(0)[:2] + 0.35 * plan.sit.support.facing  # step-turn range
        m = synth_lie_down(bed, shape, rng, plan=plan, start_xy=start,
                           start_yaw=float(np.arctan2(side, 0.0)))
        q = check_motion(m.joints, m.fps, foot_heights=m.meta["foot_heights"])
        assert q.passed, q.summary()
