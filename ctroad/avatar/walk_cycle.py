"""The legs' walk cycle, phase-locked to the distance walked.

The legs are animated, not planned: their angles are a function of the signed
distance the root has walked along its path, so a stopped avatar stands still and
one walking backwards plays the cycle in reverse. One period is one stride (two
steps). Phase 0 has both legs passing under the pelvis; at phase 0.25 the right
leg is forward and (by the arm-swing clip's convention) the left arm is forward.
"""
from __future__ import annotations

import numpy as np

from ctroad.avatar.skeleton import Skeleton


def walk_phase(distance: np.ndarray | float, stride_length: float) -> np.ndarray:
    """Signed distance walked (m) -> phase in cycles (unbounded; the fraction matters)."""
    return np.asarray(distance, dtype=float) / stride_length


def leg_angles(skeleton: Skeleton, distance: np.ndarray | float) -> np.ndarray:
    """Distance walked (n,) -> legs group values (n, 4) in the skeleton's legs order.

    Hip flexion is a sinusoid; the knee bends while its leg swings forward
    (the first half of the leg's own cycle) and is nearly straight in stance.
    """
    wc = skeleton.walk_cycle
    phi = 2 * np.pi * walk_phase(np.atleast_1d(distance), wc["stride_length"])
    right_hip = wc["hip_amplitude"] * np.sin(phi)
    left_hip = -right_hip
    right_knee = wc["knee_amplitude"] * np.clip(np.sin(phi + np.pi / 2), 0, None) ** 2
    left_knee = wc["knee_amplitude"] * np.clip(np.sin(phi - np.pi / 2), 0, None) ** 2
    values = {
        "l_hip_flex": left_hip, "l_knee_flex": left_knee,
        "r_hip_flex": right_hip, "r_knee_flex": right_knee,
    }
    return np.stack([values[name] for name in skeleton.groups["legs"]], axis=-1)
