"""The capsule template (:mod:`usdfight.physics.capsules`) as VTK wants its faces.

The preview poses every fighter's capsules with :func:`usdfight.physics.capsules.pose_capsules`
each frame and only swaps the point and normal arrays of a mesh whose faces are built once.
"""

from __future__ import annotations

import numpy as np

from usdfight.physics.capsules import CapsuleTemplate


def capsule_faces(template: CapsuleTemplate, count: int) -> np.ndarray:
    """VTK face array (``3, a, b, c`` per triangle) for ``count`` copies of ``template``."""
    vertex_count = template.directions.shape[0]
    offsets = (np.arange(count) * vertex_count)[:, None, None]
    triangles = (template.triangles[None] + offsets).reshape(-1, 3)
    return np.hstack([np.full((triangles.shape[0], 1), 3), triangles]).ravel()
