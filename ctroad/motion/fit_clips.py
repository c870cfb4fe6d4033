"""The bundled clips, written for ctroad's avatar, as another skeleton plays them.

A clip's rows are the waist's (bend, twist) or an arm's (shoulder flex, abduct, twist,
elbow flex) values of ctroad's avatar (``scenes/avatar.yaml``). An imported humanoid
whose group has those DOFs about the same axes plays them as they are. One whose DOFs
differ (an MJCF humanoid's two shoulder hinges about skewed axes, its arms bent at rest)
plays each key frame fitted onto its own DOFs:

* an **arm** points where ctroad's avatar's does: its bones (shoulder to elbow, elbow to
  wrist) along the same directions in the frame the arm hangs from, a bounded
  least-squares fit of the group's DOFs from a grid of starts. A limb's rest differs from
  file to file (hanging, a T-pose, a boxer's guard), so the directions are what a clip
  means for it;
* the **waist** turns as ctroad's avatar's does: each joint's rotation decomposed into
  its DOFs (:func:`ctroad.motion.retarget.decompose`). Every skeleton's torso stands
  upright at rest (frames are aligned with the world there), so its rotation is what a
  clip means for it.

One clip serves both arms: the right arm's DOFs must mirror the left's (the same values
mirror the motion), which the fit checks. What a group's DOFs cannot make (a twist of an
upper arm without a twist hinge) is the fit's error, reported per clip.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ctroad.avatar.kinematics import Kinematics
from ctroad.avatar.skeleton import Skeleton, load_skeleton
from ctroad.motion.clips import Clip
from ctroad.motion.retarget import compose, decompose

_GROUP_OF_CLIP = {"arm": ("hl", "hr"), "waist": ("waist",)}
_ITERATIONS = 60
_STEP = 1e-6          # finite-difference step (rad)
_STARTS_PER_DOF = 5   # the grid of starts of the arm fit (3 where a group has more than 3 DOFs)
#: The right arm's fit may differ from the left's by this much (rad) and still mirror it.
_MIRROR_RAD = 1e-4


@dataclass(frozen=True)
class ClipFit:
    """How closely a skeleton plays one clip: the largest angle (rad) between its bones
    (an arm's) or joint rotations (the waist's) and ctroad's avatar's, over the keys."""
    clip: str
    group: str
    max_rad: float
    mean_rad: float

    def report(self, skeleton: str) -> str:
        what = "bone directions" if self.group == "arm" else "rotations"
        return (f"clip {self.clip} on {skeleton}'s {self.group}: {what} within {self.mean_rad:.3f} rad "
                f"mean, {self.max_rad:.3f} max of ctroad's avatar's")


def same_dofs(skeleton: Skeleton, reference: Skeleton, group: str) -> bool:
    """Whether `skeleton`'s group has the reference's DOFs (names, order, axes)."""
    names = skeleton.groups.get(group, ())
    if names != reference.groups.get(group):
        return False
    return all(np.allclose(skeleton.dofs[d].axis, reference.dofs[d].axis, atol=1e-9) for d in names)


_FITTED: dict[int, tuple[Skeleton, dict, dict]] = {}


def clips_for(skeleton: Skeleton, clips: dict[str, Clip]) -> tuple[dict[str, Clip], tuple[ClipFit, ...]]:
    """`clips` as `skeleton` plays them, and how closely (none where its groups have
    ctroad's avatar's DOFs: the clips then play as they are). Kept per skeleton object.

    Raises:
        ValueError: the skeleton's right arm does not mirror its left."""
    reference = load_skeleton()
    todo = {name: c for name, c in clips.items()
            if not all(same_dofs(skeleton, reference, g) for g in _GROUP_OF_CLIP[c.group])}
    if not todo:
        return dict(clips), ()
    kept = _FITTED.setdefault(id(skeleton), (skeleton, {}, {}))
    _, fitted, fits = kept
    out = dict(clips)
    for name, clip in todo.items():
        key = (name, clip.times.tobytes(), clip.values.tobytes())
        if key not in fitted:
            fitted[key], fits[key] = _fit(skeleton, reference, clip)
        out[name] = fitted[key]
    return out, tuple(fits[(n, c.times.tobytes(), c.values.tobytes())] for n, c in todo.items())


def _fit(skeleton: Skeleton, reference: Skeleton, clip: Clip) -> tuple[Clip, ClipFit]:
    if clip.group == "waist":
        values, err = _fit_rotations(skeleton, reference, "waist", clip.values)
    else:
        values, err = _fit_directions(skeleton, reference, "hl", clip.values)
        right, _ = _fit_directions(skeleton, reference, "hr", clip.values)
        gap = np.abs(right - values).max()
        if gap > _MIRROR_RAD:
            raise ValueError(f"{skeleton.source or skeleton.name}: the right arm's DOFs "
                             f"({', '.join(skeleton.groups['hr'])}) do not mirror the left's "
                             f"({', '.join(skeleton.groups['hl'])}): clip {clip.name!r} fits them {gap:.3f} rad "
                             f"apart; give the right arm's DOFs the left's axes mirrored (x negated, the axis "
                             f"reversed)")
    if clip.periodic:
        values[-1] = values[0]
    values.setflags(write=False)
    return (Clip(clip.name, clip.group, clip.periodic, clip.times, values),
            ClipFit(clip.name, clip.group, float(err.max()), float(err.mean())))


def _configurations(skeleton: Skeleton, group: str, values: np.ndarray) -> np.ndarray:
    q = np.zeros((len(values), len(skeleton.dof_index)))
    q[:, skeleton.group_slice(group)] = values
    return q


def _bones(skeleton: Skeleton, group: str) -> list[tuple[str, str]]:
    """(joint, child) pairs within the group: its limb's bones."""
    joints = [j for j, g in skeleton.joint_group.items() if g == group]
    return [(skeleton.joints[c].parent, c) for c in joints if skeleton.joints[c].parent in joints]


def _directions(kin: Kinematics, bones: list[tuple[str, str]], q: np.ndarray) -> np.ndarray:
    """(n, D) -> (n, bones, 3) unit bone directions in the world (at a zero base: the
    frame the group hangs from)."""
    world = kin.world(q)
    d = np.stack([world[c][:, :3, 3] - world[j][:, :3, 3] for j, c in bones], axis=1)
    return d / np.linalg.norm(d, axis=2, keepdims=True)


def _fit_directions(skeleton: Skeleton, reference: Skeleton, side: str, values: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Each key's arm values for `skeleton`'s `side` whose bones point where the
    reference's do; (keys, dof) values and (keys,) the largest angle left (rad)."""
    ref_bones = _bones(reference, side)
    bones = _bones(skeleton, side)
    if len(bones) != len(ref_bones):
        raise ValueError(f"{skeleton.source or skeleton.name}: group {side} has {len(bones)} bones "
                         f"({bones}); ctroad's avatar's arm has {len(ref_bones)} ({ref_bones})")
    target = _directions(Kinematics(reference), ref_bones, _configurations(reference, side, values))
    kin = Kinematics(skeleton)
    lower, upper = skeleton.group_limits(side)
    k = len(lower)
    per = _STARTS_PER_DOF if k <= 3 else 3
    grid = np.stack(np.meshgrid(*[np.linspace(lo, hi, per) for lo, hi in zip(lower, upper)], indexing="ij"),
                    axis=-1).reshape(-1, k)
    n, s = len(values), len(grid)
    q = np.tile(grid, (n, 1))                                  # (n * s, k): every key from every start
    goal = np.repeat(target, s, axis=0)

    def residual(v: np.ndarray) -> np.ndarray:
        return (_directions(kin, bones, _configurations(skeleton, side, v)) - goal).reshape(len(v), -1)

    for _ in range(_ITERATIONS):
        r = residual(q)
        jac = np.empty((len(q), r.shape[1], k))
        for j in range(k):
            dq = q.copy()
            dq[:, j] += _STEP
            jac[:, :, j] = (residual(dq) - r) / _STEP
        jt = np.swapaxes(jac, 1, 2)
        step = np.linalg.solve(jt @ jac + 1e-6 * np.eye(k), -(jt @ r[:, :, None]))[:, :, 0]
        new = np.clip(q + step, lower, upper)
        if np.max(np.abs(new - q)) < 1e-10:
            q = new
            break
        q = new
    cost = (residual(q) ** 2).sum(axis=1).reshape(n, s)
    best = np.argmin(cost, axis=1)
    fitted = q.reshape(n, s, k)[np.arange(n), best]
    got = _directions(kin, bones, _configurations(skeleton, side, fitted))
    angle = np.arccos(np.clip(np.einsum("nbi,nbi->nb", got, target), -1.0, 1.0))
    return fitted, angle.max(axis=1)


def _fit_rotations(skeleton: Skeleton, reference: Skeleton, group: str, values: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Each key's waist values for `skeleton` that turn its waist joints as the
    reference's turn (joints of the same names); (keys, dof) and (keys,) the largest
    rotation left (rad)."""
    out = np.zeros((len(values), len(skeleton.groups[group])))
    err = np.zeros(len(values))
    ref_q = _configurations(reference, group, values)
    for joint in [j for j, g in skeleton.joint_group.items() if g == group and skeleton.joints[j].dofs]:
        if joint not in reference.joints or not reference.joints[joint].dofs:
            raise ValueError(f"{skeleton.source or skeleton.name}: waist joint {joint!r} is not ctroad's avatar's "
                             f"(its waist turns at {', '.join(j for j in reference.joints if reference.joints[j].dofs and reference.joint_group[j] == group)})")
        ref_dofs = reference.joints[joint].dofs
        target = compose([reference.dofs[d].axis for d in ref_dofs], ref_q[:, [reference.dof_index[d] for d in ref_dofs]])
        dofs = skeleton.joints[joint].dofs
        lower = np.array([skeleton.dofs[d].lower for d in dofs])
        upper = np.array([skeleton.dofs[d].upper for d in dofs])
        q, residual, _ = decompose(target, [skeleton.dofs[d].axis for d in dofs], lower, upper)
        first = skeleton.group_slice(group).start
        for i, d in enumerate(dofs):
            out[:, skeleton.dof_index[d] - first] = q[:, i]
        err = np.maximum(err, residual)
    return out, err

