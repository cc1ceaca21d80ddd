"""Compound sequences: smooth joins, quality over the whole clip, scene sequences end where
they should."""

from __future__ import annotations

import numpy as np
import pytest

from hsi.synth.parametric_body import BodyShape, PoseTracks, assemble
from hsi.synth.posing import to_support
from hsi.synth.quality import MAX_ACCELERATION, accelerations, check_motion
from hsi.synth.sequence import (
    MotionSequence,
    blend_join,
    scene_support,
    stand_up_and_walk,
    stand_up_walk_and_lie,
    walk_and_sit,
)
from hsi.synth.sit import HIP_CLEARANCE
from scenes.demo import demo_scene
from scenes.furniture import support_surface

JOIN_ACCELERATION = 60.0  # m/s^2 within 3 frames of a join: well under the 110 bound


def _chair_and_bed():
    chair = to_support(support_surface("chair")[0], xy=(0.0, 4.0), yaw=np.pi)
    bed = [s for s in support_surface("bed") if s.action == "lie"][0]
    return chair, to_support(bed, xy=(3.2, 0.5), yaw=np.pi / 2)


def _join_accelerations(m) -> list[float]:
    acc = accelerations(m.joints, m.fps)  # acc[k] is centred on frame k + 1
    return [float(acc[max(0, s["start"] - 4):s["start"] + 3].max())
            for s in m.meta["segments"][1:]]


def _segment_failures(m) -> list[str]:
    """Quality failures per segment. Walk segments are `hsi.synth.walk`'s own motion: there only
    the checks a join could break count (planted-height misses inside a walk's heel strikes are
    that module's business and are reported, not asserted, here)."""
    out = []
    for s in m.meta["segments"]:
        q = check_motion(m.joints[s["start"]:s["stop"]], m.fps,
                         foot_heights=m.meta["foot_heights"])
        fails = [f for f in q.failures if s["action"] != "walk" or "planted" not in f]
        out += [f"{s['action']} {s['start']}-{s['stop']}: {f}" for f in fails]
    return out


@pytest.fixture(scope="module")
def day():
    """Walk to a chair, sit, stand, walk to a bed, lie, get up (no scene: straight walks)."""
    chair, bed = _chair_and_bed()
    out = []
    for seed in range(2):
        rng = np.random.default_rng(seed)
        seq = MotionSequence(BodyShape.sample(rng), rng, start_xy=(0.0, 0.0), start_yaw=0.3)
        seq.walk_to((0.0, 3.0)).sit_down(chair).hold(1.0).stand_up()
        seq.walk_to_support(bed, "lie").lie_down(bed).hold(1.0).get_up()
        out.append((seq, seq.motion("a day")))
    return chair, bed, out


def test_whole_sequence_passes_every_check(day):
    _, _, runs = day
    for _, m in runs:
        q = check_motion(m.joints, m.fps, foot_heights=m.meta["foot_heights"],
                         require_contacts=True)
        assert q.passed, q.summary()
        assert q.bone_std_max < 1e-5  # assembled once: exact bone lengths across the joins


def test_segments_cover_the_clip_in_order(day):
    _, _, runs = day
    for seq, m in runs:
        segs = m.meta["segments"]
        assert segs[0]["start"] == 0 and segs[-1]["stop"] == len(m)
        assert all(a["stop"] == b["start"] + 1 for a, b in zip(segs[:-1], segs[1:],
                                                              strict=True))
        acts = [s["action"] for s in segs if s["action"] != "turn"]
        assert acts == ["walk", "sit", "sit", "stand up", "walk", "lie", "lie", "get up"]
        assert seq.state == "standing"


def test_no_acceleration_spikes_at_joins(day):
    _, _, runs = day
    for _, m in runs:
        joins = _join_accelerations(m)
        assert max(joins) < JOIN_ACCELERATION, joins
        assert accelerations(m.joints, m.fps).max() < MAX_ACCELERATION


def test_seated_and_lying_where_planned(day):
    chair, bed, runs = day
    for _, m in runs:
        segs = {s["action"]: s for s in m.meta["segments"]}
        seated = m.joints[segs["sit"]["stop"] - 1].astype(np.float64)
        assert chair.contains(seated[0, :2])[0]
        assert abs(seated[[1, 2], 2].mean() - chair.height - HIP_CLEARANCE) < 0.005
        lying = m.joints[segs["lie"]["stop"] - 1].astype(np.float64)
        assert bed.contains(lying[[0, 15], :2], margin=-0.05).all()


def test_blend_join_matches_the_previous_frame_smoothly():
    shape = BodyShape.from_height(1.7)
    prev = PoseTracks.standing(shape, 1)
    prev = prev.copy(spine_flex=np.full((1, 3), 0.2), shoulder_flex=np.full((1, 2), 0.6),
                     pelvis_yaw=np.array([np.pi - 0.05]))
    nxt = PoseTracks.standing(shape, 40).copy(pelvis_yaw=np.full(40, -np.pi + 0.05))
    out = blend_join(prev, nxt, 30.0)
    j = assemble(shape, PoseTracks.concatenate([prev, out.slice(1, 40)])).astype(np.float64)
    assert np.allclose(assemble(shape, out)[0], assemble(shape, prev)[0], atol=1e-6)
    assert np.allclose(out.spine_flex[-1], 0.0) and np.allclose(out.shoulder_flex[-1], 0.05)
    assert abs(out.pelvis_yaw[0] - (-np.pi - 0.05)) < 1e-9  # the short way round the wrap
    assert accelerations(j, 30.0).max() < 10.0


def test_states_are_enforced():
    seq = MotionSequence(BodyShape.from_height(1.7), np.random.default_rng(0))
    with pytest.raises(ValueError, match="seated"):
        seq.stand_up()
    chair = _chair_and_bed()[0]
    with pytest.raises(ValueError, match="walk there first"):
        seq.sit_down(chair)  # 4 m away
    seq.walk_to_support(chair).sit_down(chair)
    with pytest.raises(ValueError, match="standing"):
        seq.walk_to((1.0, 1.0))


@pytest.fixture(scope="module")
def rooms():
    return demo_scene("demo:living_room"), demo_scene("demo:bedroom")


def test_walk_to_a_chair_and_sit_in_a_scene(rooms):
    living, _ = rooms
    for seed, target in ((0, 4), (1, 7)):
        rng = np.random.default_rng(seed)
        m = walk_and_sit(living, target, BodyShape.sample(rng), rng, start_xy=(1.5, -1.5))
        assert not _segment_failures(m), _segment_failures(m)
        assert max(_join_accelerations(m)) < JOIN_ACCELERATION
        sup = scene_support(living, target, "sit")
        end = m.joints[-1].astype(np.float64)
        assert sup.contains(end[0, :2])[0]
        assert 0.14 < end[0, 2] - sup.height < 0.2
        assert np.linalg.norm(m.joints[0, 0, :2] - [1.5, -1.5]) < 0.05


def test_stand_up_walk_to_the_bed_and_lie_down(rooms):
    living, bedroom = rooms
    rng = np.random.default_rng(2)
    shape = BodyShape.sample(rng)
    m = stand_up_walk_and_lie(bedroom, 7, 2, shape, rng)
    assert not _segment_failures(m), _segment_failures(m)
    assert max(_join_accelerations(m)) < JOIN_ACCELERATION
    bed = scene_support(bedroom, 2, "lie")
    assert bed.contains(m.joints[-1, [0, 15], :2].astype(np.float64), margin=-0.05).all()
    walk = stand_up_and_walk(living, 8, (0.0, -0.6), shape, rng)
    assert not _segment_failures(walk), _segment_failures(walk)
    assert [s["action"] for s in walk.meta["segments"]][-1] == "walk"


def test_sequences_are_seeded(rooms):
    living, _ = rooms
    a = walk_and_sit(living, 7, BodyShape.from_height(1.7), np.random.default_rng(9),
                     start_xy=(0.0, -1.0))
    b = walk_and_sit(living, 7, BodyShape.from_height(1.7), np.random.default_rng(9),
                     start_xy=(0.0, -1.0))
    assert np.array_equal(a.joints, b.joints)
