"""The sample performer's skeleton and the solver that turns effector targets into joint rotations.

The skeleton is a 22-joint adult (about 1.75 m) with CMU-like joint names, built in a
T-pose (arms along +-X, legs straight down, Y up, the performer facing +Z). A take is first
authored as a :class:`Performance`: per-frame world targets for the hips, pelvis and chest
angles, hands, toes and pole directions. :func:`solve_clip` turns it into a
:class:`~usdfight.motion.skeleton.Clip` with analytic two-bone IK for arms and legs, so bone
lengths are constant by construction and a planted toe stays where the schedule put it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from usdfight.motion.skeleton import Clip, Skeleton

_JOINTS = (
    ("Hips", None, (0.0, 0.0, 0.0)),
    ("LeftUpLeg", "Hips", (0.09, -0.06, 0.0)),
    ("LeftLeg", "LeftUpLeg", (0.0, -0.42, 0.0)),
    ("LeftFoot", "LeftLeg", (0.0, -0.41, 0.0)),
    ("LeftToeBase", "LeftFoot", (0.0, -0.06, 0.13)),
    ("RightUpLeg", "Hips", (-0.09, -0.06, 0.0)),
    ("RightLeg", "RightUpLeg", (0.0, -0.42, 0.0)),
    ("RightFoot", "RightLeg", (0.0, -0.41, 0.0)),
    ("RightToeBase", "RightFoot", (0.0, -0.06, 0.13)),
    ("Spine", "Hips", (0.0, 0.10, 0.0)),
    ("Spine1", "Spine", (0.0, 0.12, 0.0)),
    ("Spine2", "Spine1", (0.0, 0.12, 0.0)),
    ("Neck", "Spine2", (0.0, 0.15, 0.0)),
    ("Head", "Neck", (0.0, 0.10, 0.02)),
    ("LeftShoulder", "Spine2", (0.03, 0.11, 0.0)),
    ("LeftArm", "LeftShoulder", (0.15, 0.0, 0.0)),
    ("LeftForeArm", "LeftArm", (0.29, 0.0, 0.0)),
    ("LeftHand", "LeftForeArm", (0.26, 0.0, 0.0)),
    ("RightShoulder", "Spine2", (-0.03, 0.11, 0.0)),
    ("RightArm", "RightShoulder", (-0.15, 0.0, 0.0)),
    ("RightForeArm", "RightArm", (-0.29, 0.0, 0.0)),
    ("RightHand", "RightForeArm", (-0.26, 0.0, 0.0)),
)
TOE_HEIGHT = 0.025
"""Height of a planted toe joint above the floor, metres."""
STANDING_HIPS_HEIGHT = 0.06 + 0.42 + 0.41 + 0.06 + TOE_HEIGHT
"""Hips joint height with straight legs and flat feet, metres (0.975)."""
LEG_LENGTHS = (0.42, 0.41)
ARM_LENGTHS = (0.29, 0.26)
MAX_FLEXION = np.radians(155.0)
"""Largest knee or elbow flexion the solver produces (human limit about 160 degrees)."""


def sample_skeleton() -> Skeleton:
    """The sample performer: 22 joints, T-pose rest, metres, Y up, facing +Z, about 1.75 m."""
    names = tuple(name for name, _, _ in _JOINTS)
    parents = [-1 if parent is None else names.index(parent) for _, parent, _ in _JOINTS]
    offsets = np.array([offset for _, _, offset in _JOINTS], dtype=float)
    return Skeleton(names, np.asarray(parents), offsets)


@dataclass
class Performance:
    """Per-frame world targets of a take (F frames), the input of :func:`solve_clip`.

    Angles are radians; yaw is about +Y (positive turns +Z toward +X, the performer's left),
    pitch about the body's X (positive leans forward), roll positive leans to the left.
    """

    hips: np.ndarray
    """``(F, 3)`` hips joint world position, metres."""
    pelvis: np.ndarray
    """``(F, 3)`` pelvis yaw, pitch, roll in world terms, radians."""
    chest: np.ndarray
    """``(F, 3)`` chest yaw, pitch, roll relative to the pelvis, spread over the spine."""
    head: np.ndarray
    """``(F, 2)`` head yaw and pitch relative to the chest, radians."""
    hands: np.ndarray
    """``(F, 2, 3)`` left and right hand (wrist) targets, metres."""
    elbow_poles: np.ndarray
    """``(F, 2, 3)`` world directions the elbows point toward."""
    toes: np.ndarray
    """``(F, 2, 3)`` left and right toe joint targets, metres."""
    foot_yaw: np.ndarray
    """``(F, 2)`` heading of each foot, radians."""
    foot_pitch: np.ndarray
    """``(F, 2)`` heel lift about the toe (positive raises the heel), radians."""
    knee_poles: np.ndarray
    """``(F, 2, 3)`` world directions the knees point toward."""
    contacts: np.ndarray
    """``(F, 2)`` bool: the foot is planted by the schedule (the toe does not move)."""


def yaw_matrix(yaw: np.ndarray) -> np.ndarray:
    """``(..., 3, 3)`` rotations about +Y by ``yaw`` radians."""
    c, s = np.cos(yaw), np.sin(yaw)
    zero, one = np.zeros_like(yaw), np.ones_like(yaw)
    return np.stack([np.stack([c, zero, s], -1), np.stack([zero, one, zero], -1),
                     np.stack([-s, zero, c], -1)], -2)


def _euler_matrix(yaw: np.ndarray, pitch: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """``(..., 3, 3)`` yaw (Y) then pitch (X, forward lean) then roll (-Z, left lean)."""
    angles = np.stack([yaw, pitch, -roll], axis=-1).reshape(-1, 3)
    mats = Rotation.from_euler("YXZ", angles).as_matrix()
    return mats.reshape(np.shape(yaw) + (3, 3))


def ankle_from_toe(toe: np.ndarray, yaw: np.ndarray, pitch: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ankle positions ``(..., 3)`` and foot rotations ``(..., 3, 3)`` from toe targets."""
    foot = _euler_matrix(yaw, pitch, np.zeros_like(yaw))
    toe_offset = np.array(_JOINTS[4][2])
    return toe - foot @ toe_offset, foot


def _soft_reach(distance: np.ndarray, lengths: tuple[float, float]) -> np.ndarray:
    """Distances squashed smoothly into the reachable band of a two-bone chain."""
    upper, lower = lengths
    longest = upper + lower
    knee = 0.97 * longest
    span = 0.998 * longest - knee
    squashed = np.where(distance > knee, knee + span * np.tanh((distance - knee) / span), distance)
    shortest = np.sqrt(upper ** 2 + lower ** 2 - 2 * upper * lower * np.cos(np.pi - MAX_FLEXION))
    return np.maximum(squashed, shortest * 1.02)


def _frame(bone: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """``(..., 3, 3)`` matrices with columns bone, normal x bone, normal."""
    return np.stack([bone, np.cross(normal, bone), normal], axis=-1)


def _two_bone(root: np.ndarray, target: np.ndarray, pole: np.ndarray,
              lengths: tuple[float, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Analytic two-bone IK: unit bone directions ``(..., 3)`` x2 and the bend-plane normal."""
    upper, lower = lengths
    reach = target - root
    distance = np.linalg.norm(reach, axis=-1, keepdims=True)
    along = reach / np.maximum(distance, 1e-9)
    distance = _soft_reach(distance, lengths)
    side = pole - np.sum(pole * along, axis=-1, keepdims=True) * along
    side /= np.maximum(np.linalg.norm(side, axis=-1, keepdims=True), 1e-9)
    cos_root = np.clip((upper ** 2 + distance ** 2 - lower ** 2) / (2 * upper * distance), -1, 1)
    sin_root = np.sqrt(1.0 - cos_root ** 2)
    mid = root + upper * (cos_root * along + sin_root * side)
    end = root + distance * along
    first = (mid - root) / upper
    second = (end - mid) / np.linalg.norm(end - mid, axis=-1, keepdims=True)
    normal = np.cross(along, side)
    return first, second, normal


def solve_clip(skeleton: Skeleton, performance: Performance, fps: float, name: str = "") -> Clip:
    """Joint rotations of ``skeleton`` reaching the targets of ``performance``: a metre clip."""
    names = skeleton.names
    idx = {n: i for i, n in enumerate(names)}
    frames = performance.hips.shape[0]
    joint_count = skeleton.joint_count
    offsets = skeleton.offsets
    gmat = np.zeros((frames, joint_count, 3, 3))
    gpos = np.zeros((frames, joint_count, 3))
    lmat = np.tile(np.eye(3), (frames, joint_count, 1, 1))

    def place(joint: str, local: np.ndarray) -> None:
        j = idx[joint]
        parent = skeleton.parents[j]
        lmat[:, j] = local
        gmat[:, j] = gmat[:, parent] @ local
        gpos[:, j] = gpos[:, parent] + gmat[:, parent] @ offsets[j]

    def place_global(joint: str, world: np.ndarray) -> None:
        parent = skeleton.parents[idx[joint]]
        place(joint, np.swapaxes(gmat[:, parent], -1, -2) @ world)

    hips = idx["Hips"]
    pel = performance.pelvis
    gmat[:, hips] = _euler_matrix(pel[:, 0], pel[:, 1], pel[:, 2])
    lmat[:, hips] = gmat[:, hips]
    gpos[:, hips] = performance.hips
    spine_local = _euler_matrix(*(performance.chest[:, k] / 3.0 for k in range(3)))
    for joint in ("Spine", "Spine1", "Spine2"):
        place(joint, spine_local)
    head_local = _euler_matrix(performance.head[:, 0] / 2.0, performance.head[:, 1] / 2.0,
                               np.zeros(frames))
    place("Neck", head_local)
    place("Head", head_local)

    for side, sign in (("Left", 1.0), ("Right", -1.0)):
        k = 0 if side == "Left" else 1
        place(f"{side}Shoulder", np.eye(3))
        place(f"{side}Arm", np.eye(3))  # provisional, to know the shoulder joint position
        shoulder = gpos[:, idx[f"{side}Arm"]]
        upper, lower, normal = _two_bone(shoulder, performance.hands[:, k],
                                         performance.elbow_poles[:, k], ARM_LENGTHS)
        rest_bone = np.array([sign, 0.0, 0.0])
        rest_normal = np.array([0.0, sign, 0.0])
        rest = _frame(rest_bone, rest_normal)
        place_global(f"{side}Arm", _frame(upper, normal) @ rest.T)
        place_global(f"{side}ForeArm", _frame(lower, normal) @ rest.T)
        place_global(f"{side}Hand", gmat[:, idx[f"{side}ForeArm"]])

        ankle, foot = ankle_from_toe(performance.toes[:, k], performance.foot_yaw[:, k],
                                     performance.foot_pitch[:, k])
        place(f"{side}UpLeg", np.eye(3))
        hip_joint = gpos[:, idx[f"{side}UpLeg"]]
        # A leg reaching forward (a kick) bends with the knee up, not toward the reach.
        reach = ankle - hip_joint
        reach /= np.maximum(np.linalg.norm(reach, axis=-1, keepdims=True), 1e-9)
        pole = performance.knee_poles[:, k]
        pole = pole / np.linalg.norm(pole, axis=-1, keepdims=True)
        forwardness = np.maximum(np.sum(reach * pole, axis=-1, keepdims=True), 0.0)
        pole = pole + 1.5 * forwardness * np.array([0.0, 1.0, 0.0])
        thigh, shin, normal = _two_bone(hip_joint, ankle, pole, LEG_LENGTHS)
        rest = _frame(np.array([0.0, -1.0, 0.0]), np.array([-1.0, 0.0, 0.0]))
        place_global(f"{side}UpLeg", _frame(thigh, normal) @ rest.T)
        place_global(f"{side}Leg", _frame(shin, normal) @ rest.T)
        place_global(f"{side}Foot", foot)
        place(f"{side}ToeBase", np.eye(3))

    lrot = Rotation.from_matrix(lmat.reshape(-1, 3, 3)).as_quat().reshape(frames, joint_count, 4)
    # Keep consecutive quaternions in one hemisphere (smooth curves for any consumer).
    flips = np.sum(lrot[1:] * lrot[:-1], axis=-1) < 0.0
    signs = np.ones((frames, joint_count))
    signs[1:] = np.where(flips, -1.0, 1.0)
    lrot *= np.cumprod(signs, axis=0)[..., None]
    lpos = np.broadcast_to(offsets, (frames, joint_count, 3)).copy()
    lpos[:, hips] = performance.hips
    return Clip(skeleton, lrot, lpos, fps, name=name)
