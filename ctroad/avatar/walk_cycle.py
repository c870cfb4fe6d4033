"""The legs' walk cycle, phase-locked to the distance walked.

The legs are animated, not planned: their angles are a function of the signed
distance the root has walked along its path, so a stopped avatar stands still and
one walking backwards plays the cycle in reverse. One period is one stride (two
steps). Phase 0 has both legs passing under the pelvis; at phase 0.25 the right
leg is forward and (by the arm-swing clip's convention) the left arm is forward.
"""
from __future__ import annotations

import weakref

import numpy as np

from ctroad.avatar.kinematics import Kinematics
from ctroad.avatar.skeleton import Shape, Skeleton, frame_with_z

#: The legs' thickness as drawn and as the playback guard checks them (m).
LEG_RADIUS = 0.06


def walk_phase(distance: np.ndarray | float, stride_length: float) -> np.ndarray:
    """Signed distance walked (m) -> phase in cycles (unbounded; the fraction matters)."""
    return np.asarray(distance, dtype=float) / stride_length


def leg_angles(skeleton: Skeleton, distance: np.ndarray | float) -> np.ndarray:
    """Distance walked (n,) -> legs group values (n, 4) in the skeleton's legs order.

    A skeleton with a captured ``leg_cycle`` plays it; otherwise hip flexion is a
    sinusoid, and the knee bends while its leg swings forward (the first half of the
    leg's own cycle) and is nearly straight in stance.
    """
    wc = skeleton.walk_cycle
    if skeleton.leg_cycle is not None:    # captured legs, phase-locked the same way
        return skeleton.leg_cycle.sample(walk_phase(np.atleast_1d(distance), wc["stride_length"]))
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


def leg_segments(skeleton: Skeleton) -> list[Shape]:
    """The legs as drawn: a capsule of :data:`LEG_RADIUS` from each joint that moves by
    a legs DOF to each of its children (hip to knee, knee to ankle), named
    ``leg:<joint>``. They are not among the skeleton's collision shapes: the legs are
    animated, and the planners keep the `stride` volume around them clear instead.

    An imported humanoid draws its legs with its own shapes (``Skeleton.leg_shapes``):
    its capsules are the legs then (its feet, boxes, are drawn only)."""
    if skeleton.leg_shapes:
        return [s for s in skeleton.leg_shapes if s.kind == "capsule"]
    leg_joints = {name for name, joint in skeleton.joints.items()
                  if any(d in joint.dofs for d in skeleton.groups.get("legs", ()))}
    segments = []
    for child in skeleton.joints.values():
        if child.parent in leg_joints:
            local = np.eye(4)
            local[:3, :3] = frame_with_z(child.offset)
            local[:3, 3] = child.offset / 2
            segments.append(Shape(f"leg:{child.parent}", child.parent, "capsule", local,
                                  radius=LEG_RADIUS, length=float(np.linalg.norm(child.offset))))
    return segments


#: Height of one box of :func:`leg_sweep` near the hips (m), where the arms reach.
SWEEP_SLICE = 0.05
#: Below this far under the root joint (m) one box holds the rest of the legs: no arm
#: reaches that low beside them.
SWEEP_DEEP = 0.45
#: Phases of the walk cycle and points along each leg's axis sampled by :func:`leg_sweep`.
_SWEEP_PHASES, _SWEEP_AXIS = 720, 64


_SWEEPS: dict[int, tuple] = {}


def leg_sweep(skeleton: Skeleton) -> list[Shape]:
    """:func:`fit_leg_sweep`, kept per skeleton object (every collision checker of a
    process builds it, and a process builds a checker per world: ~35 ms each)."""
    hit = _SWEEPS.get(id(skeleton))
    if hit is not None and hit[0]() is skeleton:
        return list(hit[1])
    boxes = fit_leg_sweep(skeleton)
    _SWEEPS[id(skeleton)] = (weakref.ref(skeleton, lambda _, k=id(skeleton): _SWEEPS.pop(k, None)), tuple(boxes))
    return boxes


def fit_leg_sweep(skeleton: Skeleton) -> list[Shape]:
    """Boxes in the root joint's frame that hold the legs as drawn at every phase of the
    walk cycle: one per horizontal slice of :data:`SWEEP_SLICE` from the hips down to
    :data:`SWEEP_DEEP`, each as wide and deep as the legs ever are within it, and one
    box for everything below. The arms are planned against these (the legs are
    animated, not planned, and checking them at every key frame's phase would need
    their motion between key frames, up to half a metre, in every motion bound).

    The boxes are fitted to samples (phases, points along each leg's axis) and grown by
    how far the legs can be from the nearest sample, so they contain the legs."""

    segments = leg_segments(skeleton)
    if not segments:
        return []
    kin = Kinematics(skeleton)
    root = next(name for name, joint in skeleton.joints.items() if joint.parent is None)
    stride = skeleton.walk_cycle["stride_length"]
    q = np.zeros((_SWEEP_PHASES, len(skeleton.dof_index)))
    q[:, skeleton.group_slice("legs")] = leg_angles(skeleton, np.linspace(0.0, stride, _SWEEP_PHASES, endpoint=False))
    world = kin.world(q)
    to_root = np.linalg.inv(world[root][0])
    t = np.linspace(-0.5, 0.5, _SWEEP_AXIS)
    points, slack = [], np.zeros(3)
    for seg in segments:
        frames = to_root @ world[seg.joint] @ seg.local                       # (P, 4, 4)
        axis = frames[:, None, :3, 3] + t[None, :, None] * seg.length * frames[:, None, :3, 2]
        points.append(axis.reshape(-1, 3))
        # A point of the leg's surface is within its radius of a point of its axis, and
        # that, per coordinate, within half a sampling step of a sample (along the axis;
        # from one phase to the next). Per coordinate: the hips only swing the legs
        # forward, so sideways the boxes are as tight as the legs.
        along = np.abs(np.diff(axis, axis=1)).max(axis=(0, 1))
        across = np.abs(np.diff(axis, axis=0)).max(axis=(0, 1))
        slack = np.maximum(slack, seg.radius + 0.5 * (along + across))
    pts = np.concatenate(points)
    top = pts[:, 1].max() + slack[1]
    cuts = list(np.arange(top, -SWEEP_DEEP, -SWEEP_SLICE)) + [-SWEEP_DEEP, pts[:, 1].min() - slack[1]]
    boxes = []
    for i, (hi, lo) in enumerate(zip(cuts[:-1], cuts[1:])):
        near = pts[(pts[:, 1] >= lo - slack[1]) & (pts[:, 1] <= hi + slack[1])]
        if not len(near):
            continue
        (x0, _, z0), (x1, _, z1) = near.min(axis=0) - slack, near.max(axis=0) + slack
        local = np.eye(4)
        local[:3, 3] = [(x0 + x1) / 2, (lo + hi) / 2, (z0 + z1) / 2]
        boxes.append(Shape(f"legs:{i}", root, "box", local, size=np.array([x1 - x0, hi - lo, z1 - z0])))
    return boxes

