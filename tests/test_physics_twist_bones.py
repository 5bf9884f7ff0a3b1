"""Twist joints of production rigs do not make physics spin the bones they sit on.

An Unreal- or HumanIK-style upper arm has a twist joint a few centimetres down the bone
beside the elbow. Written back from simulated positions, a joint with several bones below
it is turned by the rotation that best maps them (Kabsch); for nearly collinear bones the
turn about them is undetermined and spun from frame to frame (158 rad/s on the upper arms
of ``stages/demo/characters.usda`` before the fix). Such bones aim as one.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from usdfight.motion.skeleton import Skeleton, fk
from usdfight.physics.retarget import positions_to_motion
from usdfight.records import FighterMotion


def _arm() -> Skeleton:
    # root, shoulder, elbow beside a twist joint 3 cm down the upper arm, hand
    names = ("root", "upperarm", "twist", "lowerarm", "hand")
    parents = np.array([-1, 0, 1, 1, 3])
    offsets = np.array([[0.0, 1.4, 0.0], [0.2, 0.0, 0.0], [0.03, 0.0005, 0.0],
                        [0.3, 0.0, 0.0], [0.25, 0.0, 0.0]])
    return Skeleton(names, parents, offsets)


def test_a_twist_joint_beside_the_elbow_does_not_spin_the_upper_arm():
    skeleton = _arm()
    frames = 40
    angles = np.linspace(0.0, 0.8, frames)  # a slow raise of the arm about z
    lrot = np.zeros((frames, 5, 4))
    lrot[..., 3] = 1.0
    lrot[:, 1] = Rotation.from_rotvec(angles[:, None] * np.array([0.0, 0.0, 1.0])).as_quat()
    lpos = np.broadcast_to(skeleton.offsets, (frames, 5, 3)).copy()
    grot, gpos = fk(lrot, lpos, skeleton.parents)
    rng = np.random.default_rng(3)
    simulated = gpos + rng.normal(scale=0.002, size=gpos.shape)  # particles jitter by 2 mm
    motion = FighterMotion("/Shot/A", skeleton, None, lrot, lpos)  # no role joints needed
    out = positions_to_motion(motion, simulated, grot)
    arm = out.lrot[:, 1]
    steps = 2.0 * np.arccos(np.clip(np.abs(np.sum(arm[1:] * arm[:-1], axis=-1)), 0.0, 1.0))
    # The plan turns it 0.02 rad a frame; 2 mm particle jitter swings it up to about 0.1;
    # fitting both bones spun it by up to 2.9 rad a frame.
    assert steps.max() < 0.3, f"upper arm turns {steps.max():.3f} rad in a frame"
