"""Retargeting captured motion onto an avatar's DOFs through a joint map.

A joint map says, for each avatar joint, which source joints' rotations it takes
(parent first; their product is the rotation the avatar joint should make
relative to its parent). The avatar joint's rotation is its DOFs' rotations in
order (``R(a_1, q_1) R(a_2, q_2) …``), so each frame's target is decomposed into
those axes by a bounded least-squares fit (projected Gauss-Newton on the rotation
log), clamped to the DOFs' limits. What the DOFs cannot make — a sideways lean of a
waist that only bends and twists, an arm rotation past a limit — is the
decomposition's error, reported per joint as the angle left between the target and
what the avatar makes.

Both skeletons must be in ctroad's axes with their rest poses alike (bones along
the same directions at zero); :mod:`ctroad.motion.capture` converts the source's.
``root`` in a map stands for the source root's orientation less its heading: the
avatar's root only turns about the vertical (the planner steers it), so the root's
tilt goes to the joints that list it.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ctroad.avatar.skeleton import Skeleton
from ctroad.datafile import DataFileError, Document
from ctroad.motion.capture import CapturedMotion
from ctroad.rotations import axis_rotations, euler_xyz, heading_yaw, rotation_angles, rotation_vectors

_ITERATIONS = 40
_STEP = 1e-5      # finite-difference step for the Jacobian (rad)


@dataclass(frozen=True)
class JointMap:
    name: str
    source: str                             # the map's file
    joints: dict[str, tuple[str, ...]]      # avatar joint -> source joints, parent first
    # avatar joint -> the rotation (3, 3) from its rest frame to the source's bone's rest
    # frame (a T-pose's arm points out where the avatar's hangs down); none: the same rest
    rest: dict[str, np.ndarray] = field(default_factory=dict)


def load_joint_map(path: str | Path, skeleton: Skeleton) -> JointMap:
    """Raises DataFileError naming the map file and field: an avatar joint the
    skeleton does not have, or one without rotation DOFs; a rest that is not three
    angles.

    ``rest: {l_shoulder: [0, 0, 90]}`` (degrees, about x, y, z, applied x first, as a
    scene's ``rotation_deg``): how the source's bone stands at rest relative to the
    avatar's, so the joint turns by ``C_parent^T R C_joint`` (the source's rotation `R`
    seen from the avatar's rest frames)."""
    doc = Document.load(path)
    doc.mapping((), ["name", "joints", "rest"], required=["joints"])
    name = doc.string(("name",)) if "name" in doc.data else Path(path).stem
    doc.mapping(("joints",), list(doc.data["joints"] or {}))
    joints: dict[str, tuple[str, ...]] = {}
    for avatar_joint, sources in (doc.data["joints"] or {}).items():
        if avatar_joint not in skeleton.joints:
            raise doc.error(("joints", avatar_joint), f"the avatar {skeleton.name!r} has no joint {avatar_joint!r}; "
                                                      f"its joints: {', '.join(skeleton.joints)}")
        if not _rotation_dofs(skeleton, avatar_joint):
            raise doc.error(("joints", avatar_joint), f"expected a joint with rotation DOFs; {avatar_joint!r} has none")
        if not isinstance(sources, list) or not sources or not all(isinstance(s, str) and s for s in sources):
            raise doc.error(("joints", avatar_joint), f"expected a list of source joint names, got {sources!r}")
        joints[avatar_joint] = tuple(sources)
    if not joints:
        raise doc.error(("joints",), "expected at least one avatar joint")
    rest: dict[str, np.ndarray] = {}
    if "rest" in doc.data:
        doc.mapping(("rest",), list(doc.data["rest"] or {}))
        for avatar_joint in doc.data["rest"] or {}:
            if avatar_joint not in skeleton.joints:
                raise doc.error(("rest", avatar_joint), f"the avatar {skeleton.name!r} has no joint {avatar_joint!r}")
            rest[avatar_joint] = euler_xyz(np.radians(doc.vector(("rest", avatar_joint), 3)))
    return JointMap(name, str(path), joints, rest)


@dataclass(frozen=True)
class JointFit:
    """How well one avatar joint follows its target over a motion's frames."""
    joint: str
    mean_rad: float
    max_rad: float
    worst_frame: int
    clamped_frames: int     # frames where a DOF sits at a limit it would have passed


@dataclass(frozen=True)
class Retargeted:
    motion: CapturedMotion
    skeleton: Skeleton
    values: np.ndarray                  # (n, dof) over skeleton.dof_names; unmapped DOFs 0
    mapped: frozenset[str]              # the DOFs the map sets
    fits: dict[str, JointFit]

    def group(self, group: str) -> np.ndarray:
        """(n, group's dof) — raises ValueError when the map sets none of them."""
        names = self.skeleton.groups[group]
        missing = [d for d in names if d not in self.mapped]
        if missing:
            raise ValueError(f"the joint map sets no value for {', '.join(missing)} (group {group})")
        return self.values[:, self.skeleton.group_slice(group)]

    def report(self) -> str:
        lines = [f"{self.motion.name}: {self.motion.n_frames} frames, {self.motion.duration_s:.2f} s"]
        for fit in self.fits.values():
            lines.append(f"  {fit.joint:<12} error mean {fit.mean_rad:.3f} rad, max {fit.max_rad:.3f} "
                         f"(frame {fit.worst_frame}); {fit.clamped_frames} frames at a limit")
        return "\n".join(lines)


def retarget(motion: CapturedMotion, skeleton: Skeleton, joint_map: JointMap) -> Retargeted:
    """Each mapped avatar joint's DOF values over the motion's frames.

    Raises:
        DataFileError: the map names a source joint the motion does not have.
    """
    n = motion.n_frames
    values = np.zeros((n, len(skeleton.dof_names)))
    mapped: set[str] = set()
    fits: dict[str, JointFit] = {}
    for avatar_joint, sources in joint_map.joints.items():
        target = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
        for s in sources:
            target = target @ _source_rotation(motion, s, joint_map, avatar_joint)
        parent = skeleton.joints[avatar_joint].parent
        if avatar_joint in joint_map.rest or parent in joint_map.rest:   # seen from the avatar's rest frames
            target = joint_map.rest.get(parent, np.eye(3)).T @ target @ joint_map.rest.get(avatar_joint, np.eye(3))
        dofs = _rotation_dofs(skeleton, avatar_joint)
        axes = [skeleton.dofs[d].axis for d in dofs]
        lower = np.array([skeleton.dofs[d].lower for d in dofs])
        upper = np.array([skeleton.dofs[d].upper for d in dofs])
        q, residual, clamped = decompose(target, axes, lower, upper)
        for j, d in enumerate(dofs):
            values[:, skeleton.dof_index[d]] = q[:, j]
            mapped.add(d)
        worst = int(np.argmax(residual))
        fits[avatar_joint] = JointFit(avatar_joint, float(residual.mean()), float(residual[worst]), worst, int(clamped.sum()))
    return Retargeted(motion, skeleton, values, frozenset(mapped), fits)


def _source_rotation(motion: CapturedMotion, name: str, joint_map: JointMap, avatar_joint: str) -> np.ndarray:
    if name not in motion.rotations:
        raise DataFileError(joint_map.source, f"joints.{avatar_joint}",
                            f"the motion {motion.source} has no joint {name!r}; its joints: {', '.join(motion.joints)}")
    r = motion.rotations[name]
    if name == "root":
        # The avatar's root turns only about +y: keep the tilt, drop the heading.
        r = np.swapaxes(axis_rotations(np.array([0.0, 1.0, 0.0]), heading_yaw(r)), 1, 2) @ r
    return r


def _rotation_dofs(skeleton: Skeleton, joint: str) -> list[str]:
    return [d for d in skeleton.joints[joint].dofs if skeleton.dofs[d].kind == "rotation"]


def compose(axes: list[np.ndarray], q: np.ndarray) -> np.ndarray:
    """(n, k) DOF values -> (n, 3, 3): R(a_1, q_1) R(a_2, q_2) … in order."""
    out = np.broadcast_to(np.eye(3), (len(q), 3, 3)).copy()
    for j, a in enumerate(axes):
        out = out @ axis_rotations(a, q[:, j])
    return out


def decompose(target: np.ndarray, axes: list[np.ndarray], lower: np.ndarray, upper: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fit DOF values to (n, 3, 3) target rotations.

    Starts from the closed-form solutions (one axis: the best angle about it; two or
    three orthogonal axes: both branches of their Euler angles), each brought into the
    limits, refines each by bounded Gauss-Newton and keeps the best per frame.

    Returns (q (n, k) within [lower, upper], residual angle (n,) rad, clamped (n,) bool:
    the best unbounded solution lies outside the limits)."""
    n = len(target)
    best, best_err = None, np.full(n, np.inf)
    free_err = np.full(n, np.inf)
    for start in _starts(target, axes):
        free = _solve(target, axes, start, np.full(len(axes), -np.inf), np.full(len(axes), np.inf))
        free_err = np.minimum(free_err, _residual_angle(target, axes, free))
        q = _solve(target, axes, _into_limits(free, lower, upper), lower, upper)
        err = _residual_angle(target, axes, q)
        if best is None:
            best, best_err = q, err
        else:
            better = err < best_err - 1e-12
            best[better], best_err[better] = q[better], err[better]
    clamped = best_err > free_err + 1e-6
    return best, best_err, clamped


def _starts(target: np.ndarray, axes: list[np.ndarray]) -> list[np.ndarray]:
    n, k = len(target), len(axes)
    if k == 1:
        a = axes[0]
        kx = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
        # tr(R(a, t)^T T) = tr T + c + s sin t - c cos t, with s = tr(K^T T), c = tr((KK)^T T):
        # largest at t = atan2(s, -c).
        s = np.einsum("ij,nij->n", kx, target)
        c = np.einsum("ij,nij->n", kx @ kx, target)
        return [np.arctan2(s, -c)[:, None], np.zeros((n, 1))]
    a1, a2 = axes[0], axes[1]
    if k > 3 or abs(a1 @ a2) > 1e-9 or (k == 3 and (abs(axes[2] @ a1) > 1e-9 or abs(axes[2] @ a2) > 1e-9)):
        return [np.zeros((n, k))]
    a3 = np.cross(a1, a2)
    sign = 1.0 if k == 2 else float(np.sign(axes[2] @ a3))
    basis = np.stack([a1, a2, a3], axis=1)
    m = basis.T @ target @ basis          # = Rx(q1) Ry(q2) Rz(sign q3)
    b = np.arcsin(np.clip(m[:, 0, 2], -1.0, 1.0))
    a = np.arctan2(-m[:, 1, 2], m[:, 2, 2])
    c = np.arctan2(-m[:, 0, 1], m[:, 0, 0])
    branches = [np.stack([a, b, sign * c], axis=1), np.stack([a + np.pi, np.pi - b, sign * (c + np.pi)], axis=1)]
    return [br[:, :k] for br in branches] + [np.zeros((n, k))]


def _into_limits(q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Each angle shifted by whole turns to nearest the limits' middle, then clipped."""
    middle = np.where(np.isfinite(lower + upper), (lower + upper) / 2, 0.0)
    q = q - 2 * np.pi * np.round((q - middle) / (2 * np.pi))
    return np.clip(q, lower, upper)


def _residual(target: np.ndarray, axes: list[np.ndarray], q: np.ndarray) -> np.ndarray:
    return rotation_vectors(np.swapaxes(compose(axes, q), 1, 2) @ target)


def _residual_angle(target: np.ndarray, axes: list[np.ndarray], q: np.ndarray) -> np.ndarray:
    return rotation_angles(np.swapaxes(compose(axes, q), 1, 2) @ target)


def _solve(target, axes, q, lower, upper) -> np.ndarray:
    """Projected, damped Gauss-Newton on |log(R(q)^T target)|^2, all frames at once."""
    k = len(axes)
    for _ in range(_ITERATIONS):
        r = _residual(target, axes, q)                                  # (n, 3)
        jac = np.empty((len(q), 3, k))
        for j in range(k):
            dq = q.copy()
            dq[:, j] += _STEP
            jac[:, :, j] = (_residual(target, axes, dq) - r) / _STEP
        jtj = np.swapaxes(jac, 1, 2) @ jac + 1e-6 * np.eye(k)
        step = np.linalg.solve(jtj, -(np.swapaxes(jac, 1, 2) @ r[:, :, None]))[:, :, 0]
        new = np.clip(q + step, lower, upper)
        if np.max(np.abs(new - q)) < 1e-8:
            return new
        q = new
    return q
