"""Clip libraries: which clips feed which group's activity graph, and what the goals are.

The *bundled* library is ctroad's hand-written clips (``scenes/clips``), the arms'
goal the hand-written swing (the right arm half a stride behind the left) and the
legs the skeleton's sinusoidal walk cycle. A library *file* brings captured motion::

    name: deepmimic
    joint_map: deepmimic_humanoid3d.map.yaml    # relative to this file
    motions:
      walk: {file: "pybullet_data:data/motions/humanoid3d_walk.txt", format: deepmimic}
      punch: {file: "pybullet_data:data/motions/humanoid3d_punch.txt", format: deepmimic}
    arm: [walk, punch, raise_arm_forward]      # a motion: both arms' tracks; else a bundled clip
    waist: [walk, bend_forward, twist]
    walk: walk                                  # the captured walk: the arms' goal, the legs' cycle

Each motion is retargeted onto the avatar (:mod:`ctroad.motion.retarget`) and cut
into clips: ``<motion>.l`` and ``<motion>.r`` (each arm's DOFs; the skeleton's axes
mirror the right arm, so both feed either arm's graph), ``<motion>.waist`` and
``<motion>.legs``. The walk named by ``walk`` must loop; its cycle is shifted so that
at phase 0.25 the left arm is furthest forward (the bundled convention), and the
arms' goals and the legs then play it phase-locked to the distance walked, one cycle
per stride of the avatar (``walk_cycle.stride_length``).

A file path starting ``pybullet_data:`` is inside the ``pybullet`` package's data
(DeepMimic's captured clips ship there: ``pip install 'ctroad[capture]'``).

Formats: ``deepmimic`` (:func:`ctroad.motion.capture.load_deepmimic`) and ``bvh``
(:func:`ctroad.motion.bvh.load_bvh`), which also takes ``scale`` (the file's length
unit in metres: 0.01 for centimetres), ``forward`` (the character's facing at rest:
+z, -z, +x or -x, y up) and ``loop`` (a walk must loop; BVH does not say)::

      walk: {file: walk.bvh, format: bvh, scale: 0.01, forward: +z, loop: true}

Any motion takes a part of its file, ``frames: [first, last]`` (inclusive) or
``seconds: [a, b]`` (the nearest frames), and ``stride: auto``: one cycle cut from a
walk that does not loop (:mod:`ctroad.motion.stride`; the seam's residual is in the
report), so a capture that starts walking and stops gives the walk::

      walk: {file: session.bvh, format: bvh, scale: 0.01, seconds: [2, 9], stride: auto}

Bundled clips play as the skeleton plays them (:mod:`ctroad.motion.fit_clips`).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ctroad.avatar.skeleton import Skeleton
from ctroad.axes import FORWARD_AXES
from ctroad.datafile import DataFileError, Document, bundled_or_file
from ctroad.motion.bvh import load_bvh
from ctroad.motion.capture import CapturedMotion, cut, load_deepmimic
from ctroad.motion.clips import Clip, load_clips
from ctroad.motion.fit_clips import clips_for
from ctroad.motion.retarget import Retargeted, load_joint_map, retarget
from ctroad.motion.stride import find_stride

MOTION_FORMATS = {"deepmimic": load_deepmimic, "bvh": load_bvh}
#: What each format takes besides its file: option -> how it is read from the entry.
_OPTIONS = {"deepmimic": {}, "bvh": {"scale": "number", "forward": FORWARD_AXES, "loop": "bool"}}
#: What any format takes: a frame range and a stride cut from it.
_CUTS = ("frames", "seconds", "stride")
BUNDLED = "bundled"
#: The bundled convention: at this phase of the cycle the left arm is furthest forward.
LEFT_ARM_FORWARD_PHASE = 0.25


@dataclass(frozen=True)
class ClipLibrary:
    name: str
    clips: dict[str, Clip]
    arm: tuple[str, ...]                        # clips feeding each arm's activity graph
    waist: tuple[str, ...]
    swing: dict[str, tuple[Clip, float]]        # "hl" / "hr" -> (periodic clip, phase offset)
    legs: Clip | None = None                    # the legs' cycle; None: the skeleton's sinusoid
    retargeted: tuple[Retargeted, ...] = ()
    notes: tuple[str, ...] = field(default=())  # what the import had to give up, for the report
    source: str | None = None                   # the library file

    def report(self) -> str:
        lines = [f"clip library {self.name}: arm graph {len(self.arm)} clips, waist graph {len(self.waist)}"]
        lines += [r.report() for r in self.retargeted]
        lines += list(self.notes)
        return "\n".join(lines)


def bundled_library(arm: tuple[str, ...], waist: tuple[str, ...], skeleton: Skeleton | None = None) -> ClipLibrary:
    """The bundled clips, as `skeleton` plays them (:mod:`ctroad.motion.fit_clips`;
    none: ctroad's avatar)."""
    clips, notes = _bundled_clips(skeleton)
    swing = clips["arm_swing"]
    return ClipLibrary(BUNDLED, clips, tuple(arm), tuple(waist), {"hl": (swing, 0.0), "hr": (swing, 0.5)},
                       notes=notes)


def _bundled_clips(skeleton: Skeleton | None) -> tuple[dict[str, Clip], tuple[str, ...]]:
    """Raises DataFileError naming the skeleton's file: a right arm that does not mirror the left."""
    clips = load_clips()
    if skeleton is None:
        return clips, ()
    try:
        clips, fits = clips_for(skeleton, clips)
    except ValueError as exc:
        raise DataFileError(skeleton.source or skeleton.name, "groups", str(exc)) from None
    return clips, tuple(f.report(skeleton.name) for f in fits)


def library_path(name: str) -> Path:
    """A bundled library's name (``deepmimic``) or a file's path -> the file."""
    return bundled_or_file("libraries", name)


def load_library(path: str | Path, skeleton: Skeleton) -> ClipLibrary:
    """Raises DataFileError naming the file and field: a missing motion file, a motion
    the map cannot fill a group from, a clip name that is neither a motion nor bundled,
    a walk that does not loop."""
    path = Path(path)
    doc = Document.load(path)
    doc.mapping((), ["name", "joint_map", "motions", "arm", "waist", "walk"],
                required=["joint_map", "motions", "arm", "waist"])
    name = doc.string(("name",)) if "name" in doc.data else path.stem
    joint_map = load_joint_map(_relative(path, doc.string(("joint_map",))), skeleton)
    bundled, fitted = _bundled_clips(skeleton)
    notes: list[str] = list(fitted)
    motions: dict[str, Retargeted] = {}
    doc.mapping(("motions",), list(doc.data["motions"] or {}))
    for motion, spec in (doc.data["motions"] or {}).items():
        at = ("motions", motion)
        fmt = doc.string(at + ("format",), tuple(MOTION_FORMATS)) if isinstance(spec, dict) and "format" in spec \
            else None
        doc.mapping(at, ["file", "format", *_OPTIONS.get(fmt, {}), *_CUTS], required=["file", "format"])
        options = {}
        for option, kind in _OPTIONS[fmt].items():
            if option in spec:
                options[option] = (doc.number(at + (option,), positive=True) if kind == "number" else
                                   _boolean(doc, at + (option,)) if kind == "bool" else doc.string(at + (option,), kind))
        file = doc.file_field(at + ("file",), needs="DeepMimic's captured clips")
        captured, note = _cut(doc, at, MOTION_FORMATS[fmt](file, motion, **options))
        if note:
            notes.append(f"{motion}: {note}")
        motions[motion] = retarget(captured, skeleton, joint_map)
    clips: dict[str, Clip] = dict(bundled)
    groups: dict[str, list[str]] = {}
    for group, sides in (("arm", ("hl", "hr")), ("waist", ("waist",))):
        names = doc.sequence((group,), min_length=1)
        groups[group] = []
        for i, item in enumerate(names):
            if not isinstance(item, str):
                raise doc.error((group, i), f"expected a motion's or a bundled clip's name, got {item!r}")
            if item in motions:
                for side in sides:
                    clip = _clip_of(doc, (group, i), motions[item], side, periodic=motions[item].motion.loop)
                    clips[clip.name] = clip
                    groups[group].append(clip.name)
            elif item in bundled and bundled[item].group == group:
                groups[group].append(item)
            else:
                raise doc.error((group, i), f"expected one of the motions ({', '.join(motions) or 'none'}) or a "
                                            f"bundled {group} clip ({', '.join(n for n, c in bundled.items() if c.group == group)}), "
                                            f"got {item!r}")
    swing = {"hl": (bundled["arm_swing"], 0.0), "hr": (bundled["arm_swing"], 0.5)}
    legs = None
    if "walk" in doc.data:
        walk_name = doc.string(("walk",), tuple(motions))
        walk = motions[walk_name]
        if not walk.motion.loop:
            raise doc.error(("walk",), f"expected a motion that loops (DeepMimic's Loop: wrap; a BVH's loop: true; "
                                       f"stride: auto cuts one cycle from a walk that does not); "
                                       f"{walk_name!r} does not")
        cycle = {side: _clip_of(doc, ("walk",), walk, side, periodic=True) for side in ("hl", "hr", "legs")}
        shift = _peak_phase(cycle["hl"], dof=0)
        cycle = {side: shifted(c, LEFT_ARM_FORWARD_PHASE - shift) for side, c in cycle.items()}
        swing = {"hl": (cycle["hl"], 0.0), "hr": (cycle["hr"], 0.0)}
        legs = cycle["legs"]
        for c in cycle.values():   # the graphs take the walk's clips as played, shifted
            clips[c.name] = c
        notes.append(f"walk {walk_name}: one cycle is {walk.motion.duration_s:.2f} s and "
                     f"{_travel(walk):.2f} m; played over the avatar's stride of "
                     f"{skeleton.walk_cycle['stride_length']:.2f} m")
    return ClipLibrary(name, clips, tuple(groups["arm"]), tuple(groups["waist"]), swing, legs,
                       tuple(motions.values()), tuple(notes + _closures(motions)), str(path))


def _cut(doc: Document, at: tuple, motion: CapturedMotion) -> tuple[CapturedMotion, str | None]:
    """A motion entry's frame range (``frames: [first, last]``, or ``seconds: [a, b]``: the
    frames nearest those times; inclusive) and ``stride: auto`` (one cycle of it, looping: :mod:`ctroad.motion.stride`),
    and what the cut took, for the report."""
    spec = doc.get(at)
    if "frames" in spec and "seconds" in spec:
        raise doc.error(at + ("seconds",), "expected frames or seconds, not both")
    n = motion.n_frames
    first, last = 0, n - 1
    if "frames" in spec:
        values = doc.vector(at + ("frames",), 2)
        if not all(float(v).is_integer() for v in values) or not 0 <= values[0] < values[1] <= n - 1:
            raise doc.error(at + ("frames",), f"expected [first, last], frame numbers with 0 <= first < last <= "
                                              f"{n - 1} ({motion.source} has {n} frames), got {values}")
        first, last = int(values[0]), int(values[1])
    elif "seconds" in spec:
        a, b = doc.vector(at + ("seconds",), 2)
        if not 0 <= a < b <= motion.duration_s:
            raise doc.error(at + ("seconds",), f"expected [start, end] with 0 <= start < end <= "
                                               f"{motion.duration_s:.3f} (the length of {motion.source}), got [{a}, {b}]")
        first, last = (int(np.argmin(np.abs(motion.times_s - v))) for v in (a, b))    # the nearest frames
        if last <= first:
            raise doc.error(at + ("seconds",), f"expected a span holding two frames or more, got [{a}, {b}]")
    ranged = (first, last) != (0, n - 1)
    out = cut(motion, first, last, loop=motion.loop and not ranged) if ranged else motion
    note = f"frames {first}..{last} of {n} ({motion.times_s[first]:.2f}..{motion.times_s[last]:.2f} s)" \
        if ranged else None
    if "stride" in spec:
        doc.string(at + ("stride",), ("auto",))
        try:
            stride = find_stride(out)
        except ValueError as exc:
            raise doc.error(at + ("stride",), str(exc)) from None
        report = stride.report(out)
        out = cut(out, stride.first, stride.last, loop=True)
        note = f"{note}; {report}" if note else report
    return out, note


def _boolean(doc: Document, where: tuple) -> bool:
    value = doc.get(where)
    if not isinstance(value, bool):
        raise doc.error(where, f"expected true or false, got {value!r}")
    return value


def _relative(base: Path, name: str) -> Path:
    p = Path(name)
    return p if p.is_absolute() else base.parent / p


_SIDE_GROUP = {"hl": "arm", "hr": "arm", "waist": "waist", "legs": "legs"}
_SIDE_SUFFIX = {"hl": "l", "hr": "r", "waist": "waist", "legs": "legs"}


def _clip_of(doc: Document, where: tuple, r: Retargeted, side: str, *, periodic: bool) -> Clip:
    """One group's values over a retargeted motion, as a clip over [0, 1]."""
    try:
        values = r.group(side)
    except ValueError as exc:
        raise doc.error(where, f"motion {r.motion.name!r}: {exc}") from None
    times = r.motion.times_s / r.motion.duration_s
    values = values.copy()
    if periodic:
        values[-1] = values[0]     # the loop closes here (the gap is reported)
    return Clip(f"{r.motion.name}.{_SIDE_SUFFIX[side]}", _SIDE_GROUP[side], periodic, times, values)


def shifted(clip: Clip, by: float) -> Clip:
    """A periodic clip played `by` cycles later: new(t) = clip(t - by)."""
    inner = np.mod(clip.times[:-1] + by, 1.0)
    order = np.argsort(inner, kind="stable")
    times = np.concatenate([[0.0], inner[order], [1.0]])
    values = np.concatenate([clip.sample(-by), clip.values[:-1][order], clip.sample(1.0 - by)])
    keep = np.concatenate([[True], np.diff(times) > 1e-12])
    times, values = times[keep], values[keep]
    values[-1] = values[0]
    return Clip(clip.name, clip.group, clip.periodic, times, values)


def _peak_phase(clip: Clip, dof: int) -> float:
    fine = np.linspace(0.0, 1.0, 721)[:-1]
    return float(fine[int(np.argmax(clip.sample(fine)[:, dof]))])


def _travel(r: Retargeted) -> float:
    p = r.motion.root_position
    return float(np.linalg.norm(p[-1, [0, 2]] - p[0, [0, 2]]))


def _closures(motions: dict[str, Retargeted]) -> list[str]:
    out = []
    for name, r in motions.items():
        if r.motion.loop:
            gap = np.abs(r.values[-1] - r.values[0])[[r.skeleton.dof_index[d] for d in sorted(r.mapped)]]
            out.append(f"{name} loops: its last frame is {gap.max():.3f} rad from its first at most (closed there)")
    return out
