"""The SMPL 22-joint skeleton that every motion in this project is expressed on.

Joint order, parents, kinematic chains and the HumanML3D "raw offsets" (unit bone directions of
the rest pose in HumanML3D's y-up frame) are the published conventions; the body-part groups are
the ones MSQ's scales are built from (DESIGN.md, "Scales").
"""

from __future__ import annotations

import numpy as np

JOINT_NAMES: tuple[str, ...] = (
    "pelvis", "l_hip", "r_hip", "spine1", "l_knee", "r_knee", "spine2", "l_ankle", "r_ankle",
    "spine3", "l_foot", "r_foot", "neck", "l_collar", "r_collar", "head", "l_shoulder",
    "r_shoulder", "l_elbow", "r_elbow", "l_wrist", "r_wrist",
)  # fmt: skip
NUM_JOINTS = len(JOINT_NAMES)
JOINT_INDEX: dict[str, int] = {name: i for i, name in enumerate(JOINT_NAMES)}

# parent of each joint; -1 for the root
PARENTS: tuple[int, ...] = (
    -1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19,
)  # fmt: skip

# HumanML3D's chains: right leg, left leg, spine to head, right arm, left arm
KINEMATIC_CHAINS: tuple[tuple[int, ...], ...] = (
    (0, 2, 5, 8, 11),
    (0, 1, 4, 7, 10),
    (0, 3, 6, 9, 12, 15),
    (9, 14, 17, 19, 21),
    (9, 13, 16, 18, 20),
)

# HumanML3D's t2m_raw_offsets: rest-pose bone direction of each joint from its parent, y-up,
# the body facing +z (left is +x).
RAW_OFFSETS = np.array(
    [
        [0, 0, 0], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, -1, 0], [0, 1, 0],
        [0, -1, 0], [0, -1, 0], [0, 1, 0], [0, 0, 1], [0, 0, 1], [0, 1, 0], [1, 0, 0],
        [-1, 0, 0], [0, 0, 1], [0, -1, 0], [0, -1, 0], [0, -1, 0], [0, -1, 0], [0, -1, 0],
        [0, -1, 0],
    ],
    dtype=np.float64,
)  # fmt: skip

# Bone lengths (metres) of the canonical body that h3d263 retargets every motion to, as
# HumanML3D retargets to one reference subject. These are the bone lengths of an adult of about
# 1.70 m (SMPL-neutral-like proportions); the pelvis entry is unused.
CANONICAL_BONE_LENGTHS = np.array(
    [
        0.0, 0.110, 0.110, 0.130, 0.420, 0.420, 0.150, 0.430, 0.430, 0.060, 0.140, 0.140,
        0.230, 0.080, 0.080, 0.100, 0.120, 0.120, 0.270, 0.270, 0.250, 0.250,
    ],
    dtype=np.float64,
)  # fmt: skip

# Body-part groups (DESIGN.md). Every joint belongs to exactly one group.
BODY_PARTS: dict[str, tuple[int, ...]] = {
    "pelvis": (0,),
    "torso": (3, 6, 9),
    "legs": (1, 2, 4, 5, 7, 8, 10, 11),
    "arms": (13, 14, 16, 17, 18, 19, 20, 21),
    "head": (12, 15),
}
UPPER_BODY: tuple[int, ...] = tuple(sorted(BODY_PARTS["torso"] + BODY_PARTS["arms"]
                                           + BODY_PARTS["head"]))
LOWER_BODY: tuple[int, ...] = tuple(sorted(BODY_PARTS["pelvis"] + BODY_PARTS["legs"]))

# joints used for facing and foot contact (HumanML3D's face_joint_indx, fid_l, fid_r)
FACE_JOINTS = (JOINT_INDEX["r_hip"], JOINT_INDEX["l_hip"],
               JOINT_INDEX["r_shoulder"], JOINT_INDEX["l_shoulder"])
FOOT_LEFT = (JOINT_INDEX["l_ankle"], JOINT_INDEX["l_foot"])
FOOT_RIGHT = (JOINT_INDEX["r_ankle"], JOINT_INDEX["r_foot"])
FEET = FOOT_LEFT + FOOT_RIGHT
#: (hip, knee, ankle, toe base) of each leg, left then right (the foot cleanup's IK chains)
LEGS: tuple[tuple[int, int, int, int], ...] = tuple(
    tuple(JOINT_INDEX[f"{side}_{name}"] for name in ("hip", "knee", "ankle", "foot"))
    for side in ("l", "r"))

# Joints with several children get a full orientation from two bones in inverse kinematics:
# joint -> (primary child, left child, right child); the across vector runs right -> left.
BRANCHES: dict[int, tuple[int, int, int]] = {0: (3, 1, 2), 9: (12, 13, 14)}


def children(joint: int) -> list[int]:
    """Indices of the joints whose parent is `joint`."""
    return [j for j, p in enumerate(PARENTS) if p == joint]


def canonical_offsets() -> np.ndarray:
    """Rest-pose offsets `(22, 3)` of the canonical body, y-up, facing +z."""
    return RAW_OFFSETS * CANONICAL_BONE_LENGTHS[:, None]


def bone_lengths(joints: np.ndarray) -> np.ndarray:
    """Per-frame bone lengths `(..., 22)` of joints `(..., 22, 3)`; the root entry is 0."""
    joints = np.asarray(joints)
    parents = np.array(PARENTS)
    vec = joints[..., 1:, :] - joints[..., parents[1:], :]
    out = np.zeros(joints.shape[:-1], dtype=joints.dtype)
    out[..., 1:] = np.linalg.norm(vec, axis=-1)
    return out


def standing_height(joints: np.ndarray) -> float:
    """Height (m) of the body from the lowest foot joint to the head joint, median over frames,
    plus a head-top allowance; used to check unit conversions of imported mocap."""
    joints = np.asarray(joints, dtype=np.float64)
    head = joints[:, JOINT_INDEX["head"], 2]
    feet = joints[:, list(FEET), 2].min(axis=1)
    # the SMPL head joint sits about 0.1 m below the top of the skull
    return float(np.median(head - feet) + 0.10)
