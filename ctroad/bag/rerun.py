"""Re-run a recorded pipeline run's planner inputs through fresh local planners.

This is how a planner change is regression-tested on recorded data: each local
group's planner (the same one the run used, or another chosen by name) is fed the
inputs its node received, in the recorded order, and its answers are compared with
the recorded ones segment by segment.

Inputs per call, as ``nodes/local_planner.py`` receives them: the segment's /plan/root
answer and, for an arm, the recorded /plan/waist answer (so each group is tested on
the very inputs it had, whatever the re-run waist answers). Calls are the node's,
made by the same segment protocol (:class:`ctroad.session.protocol.GroupInbox` and
:class:`~ctroad.session.protocol.WaistRetry`, then
:func:`~ctroad.session.protocol.plan_group`): a root that failed is not planned, an
arm plans once the waist succeeded on that segment (on each of the waist's answers:
the waist is planned again, avoiding what the arms could not get past, when an arm
fails under it), and a segment's call drops the older ones still waiting. Every such
call is made, failed ones included, because a planner's activity graph grows with
each call (Enhance): skipping one would change every later answer.

Each group gets its own :class:`World` and :class:`GroupPlanner`, as each node has its
own process. Identical means bit for bit: success, key frames (float64 bytes),
expanded / checks / added, budget exhausted and reason (the wall time is not compared).
"""
from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TextIO

import numpy as np

from ctroad.bag import BagError
from ctroad.bag.reader import BagReader
from ctroad.bag.runlog import scene_file, scene_info
from ctroad.messages.avatar import GROUP_TOPICS, PLAN_ROOT, PLAN_WAIST, SCENE, GroupPlan, SceneInfo
from ctroad.messages.runtime import PARAMS, NodeParams
from ctroad.planning import registry
from ctroad.planning.segment import GroupPlanner
from ctroad.progress import bar as progress_bar
from ctroad.session import World
from ctroad.session.protocol import LOCAL_ORDER as GROUPS
from ctroad.session.protocol import GroupCall, GroupInbox, WaistRetry, plan_group
from ctroad.session.wire import group_from_message, group_message, root_from_message

STATUSES = ("identical", "differing", "failed", "unrecorded")


@dataclass
class RecordedRun:
    path: Path
    info: SceneInfo
    node_params: dict[str, dict]                 # group -> its planner node's parameters
    calls: list[GroupCall]                       # every group's calls, in recorded order
    answers: dict[str, dict[tuple[int, int], GroupPlan]]   # group -> (segment, attempt) -> recorded answer
    duplicates: int = 0                          # answers for a call already answered
    avatar: str = ""                             # whose pipeline, in a log of several avatars


def read_run(path: str | Path, avatar: str = "") -> RecordedRun:
    """The planner inputs and answers of a recorded run (`avatar`'s, in a log of
    several: its namespace's topics and nodes). Raises BagError if the log has no
    /scene (not a pipeline run; in a log of several, the error names the avatars)."""
    info: SceneInfo | None = None
    node_params: dict[str, dict] = {}
    calls: list[GroupCall] = []
    answers: dict[str, dict[tuple[int, int], GroupPlan]] = {g: {} for g in GROUPS}
    duplicates = 0
    inboxes = {g: GroupInbox(g) for g in GROUPS}   # what each planner node held
    retry = WaistRetry()                           # the waist node's backtracking
    waist_calls: dict[tuple[int, int], GroupCall] = {}

    def made(new: list[GroupCall]) -> None:
        for call in new:
            calls.append(call)
            if call.group == "waist":
                waist_calls[(call.segment, call.attempt)] = call

    ns = f"/{avatar}" if avatar else ""
    scene_topic, root_topic = ns + SCENE.name, ns + PLAN_ROOT.name
    answer_topic = {ns + GROUP_TOPICS[g].name: g for g in GROUPS}
    topics = [scene_topic, PARAMS.name, root_topic, *answer_topic]
    with BagReader(path) as bag:
        for topic, _, msg in bag.decoded(topics):
            if topic == scene_topic:
                info = info or msg
            elif topic == PARAMS.name:
                assert isinstance(msg, NodeParams)
                mine = msg.node.startswith(f"{avatar}/") if avatar else "/" not in msg.node
                if mine and msg.params.get("group") in GROUPS and "planner" in msg.params:
                    node_params[msg.params["group"]] = msg.params
            elif topic == root_topic:
                # replayed by the work budget alone: a recorded deadline is past
                root = replace(root_from_message(msg), deadline_ns=0)
                for g in GROUPS:
                    made(inboxes[g].add_root(root))
            else:
                group = answer_topic[topic]
                key = (msg.segment, msg.attempt)
                if key in answers[group]:
                    duplicates += 1
                    continue
                answers[group][key] = msg
                result = group_from_message(msg)
                if topic == ns + PLAN_WAIST.name:
                    if key in waist_calls:
                        retry.add_own(waist_calls[key], result)
                    for g in ("hl", "hr"):
                        made(inboxes[g].add_waist(msg.segment, msg.attempt, result))
                else:
                    again = retry.add_arm(msg.segment, group, msg.attempt, result)
                    made([again] if again is not None else [])
    if info is None:

        scene_info(path, avatar)     # raises, naming the avatars a log of several holds
        raise BagError(f"{path}: no {scene_topic} message (not a pipeline run, or recorded without it)")
    return RecordedRun(Path(path), info, node_params, calls, answers, duplicates, avatar)


@dataclass
class Outcome:
    """How one re-run answer compares with the recorded one."""

    group: str
    segment: int
    status: str                       # one of STATUSES
    details: list[str] = field(default_factory=list)
    recorded_success: bool | None = None
    rerun_success: bool | None = None
    max_dq: float | None = None       # max |Δ joint| over the key frames (rad), both succeeded
    attempt: int = 0                  # the waist's answer to the segment it was planned on

    def describe(self) -> str:
        return self.status + (f": {'; '.join(self.details)}" if self.details else "")


def compare(group: str, segment: int, rec: GroupPlan | None, new: GroupPlan, attempt: int = 0) -> Outcome:
    """Bit-for-bit comparison of a re-run answer with the recorded one."""
    out = Outcome(group, segment, "identical", rerun_success=new.success, attempt=attempt)
    if rec is None:
        out.status = "unrecorded"
        out.details.append("the log holds no recorded answer for this call")
        return out
    out.recorded_success = rec.success
    a, b = np.asarray(rec.keyframes, np.float64), np.asarray(new.keyframes, np.float64)
    if rec.success != new.success:
        out.details.append(f"success {rec.success} -> {new.success}")
    if a.shape != b.shape:
        if rec.success == new.success:
            out.details.append(f"key frames {a.shape} -> {b.shape}")
    elif a.tobytes() != b.tobytes():
        out.max_dq = float(np.max(np.abs(a - b))) if a.size else 0.0
        out.details.append(f"max joint difference {out.max_dq:.3g} rad")
    for name in ("checks", "expanded", "added", "budget_exhausted", "reason", "reached", "partial"):
        x, y = getattr(rec, name), getattr(new, name)
        if x != y:
            out.details.append(f"{name} {x!r} -> {y!r}" if name == "reason" else f"{name} {x} -> {y}")
    if out.details:
        out.status = "differing"
    return out


@dataclass
class RerunReport:
    path: Path
    info: SceneInfo
    recorded_planner: dict[str, str]
    planner: str
    seeds: dict[str, int]
    outcomes: list[Outcome]
    not_replayed: dict[str, list[int]]        # recorded answers whose inputs are not in the log
    duplicates: int
    elapsed_s: float

    def counts(self, group: str) -> dict[str, int]:
        mine = [o for o in self.outcomes if o.group == group]
        c = {s: sum(o.status == s for o in mine) for s in STATUSES}
        c["calls"] = len(mine)
        c["recorded_ok"] = sum(bool(o.recorded_success) for o in mine)
        c["rerun_ok"] = sum(bool(o.rerun_success) for o in mine)
        return c

    @property
    def all_identical(self) -> bool:
        return all(o.status in ("identical", "unrecorded") for o in self.outcomes)

    def _header(self) -> list[tuple[str, str]]:
        rec = ", ".join(sorted(set(self.recorded_planner.values())))
        seeds = ", ".join(sorted({str(s) for s in self.seeds.values()}))
        return [("log", str(self.path)), ("scene", self.info.name),
                ("recorded planner", rec), ("re-run planner", self.planner), ("seed", seeds),
                ("segments", str(len({o.segment for o in self.outcomes}))),
                ("re-run time", f"{self.elapsed_s:.2f} s")]

    def _rows(self) -> list[list[str]]:
        rows = []
        for g in GROUPS:
            c = self.counts(g)
            dq = [o.max_dq for o in self.outcomes if o.group == g and o.max_dq is not None]
            rows.append([g, str(c["calls"]), str(c["identical"]), str(c["differing"]), str(c["failed"]),
                         str(c["unrecorded"]), str(c["recorded_ok"]), str(c["rerun_ok"]),
                         f"{max(dq):.3g}" if dq else "-"])
        return rows

    _COLUMNS = ["group", "calls", "identical", "differing", "failed", "unrecorded", "recorded ok",
                "re-run ok", "max |dq| (rad)"]

    def format(self) -> str:
        """The summary table and the segments that are not identical (for a terminal)."""
        lines = [f"{k + ':':<18}{v}" for k, v in self._header()]
        rows = [self._COLUMNS] + self._rows()
        widths = [max(len(r[i]) for r in rows) for i in range(len(self._COLUMNS))]
        lines.append("")
        lines += ["  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(r, widths)))
                  for r in rows]
        odd = [o for o in self.outcomes if o.status in ("differing", "failed")]
        if odd:
            lines += ["", "not identical:"]
            lines += [f"  segment {o.segment:>3} {o.group:<5} {o.describe()}" for o in odd]
        else:
            lines += ["", "every re-run answer is identical to the recorded one"]
        lines += self._notes()
        return "\n".join(lines)

    def _notes(self) -> list[str]:
        notes = []
        for g, segs in self.not_replayed.items():
            if segs:
                notes.append(f"note: {g}: recorded answers for segments {_ranges(segs)} have no recorded "
                             "inputs (a planner restarted, or the log starts late); not compared")
        if self.duplicates:
            notes.append(f"note: {self.duplicates} recorded answers repeat a segment already answered; "
                         "the first one is compared")
        return notes

    def markdown(self) -> str:
        """The report as Markdown: settings, summary table, one row per segment."""
        md = [f"# Re-run of `{self.path.name}`", ""]
        md += [f"- **{k}**: {v}" for k, v in self._header()]
        md += ["", "Identical means bit for bit: success, key frames, expanded, checks, added, budget "
               "exhausted and reason (wall time is not compared). Each group was fed its recorded "
               "inputs (/plan/root, and for the arms the recorded /plan/waist answer) in the "
               "recorded order, failed calls included.", "", "## Summary", ""]
        md += _md_table(self._COLUMNS, self._rows())
        md += ["", "## Segments", ""]
        by_seg: dict[tuple[int, int], dict[str, Outcome]] = {}
        for o in self.outcomes:
            by_seg.setdefault((o.segment, o.attempt), {})[o.group] = o
        rows = [[str(s) if not k else f"{s} (waist answer {k + 1})"]
                + [by_seg[(s, k)][g].describe() if g in by_seg[(s, k)] else "not called" for g in GROUPS]
                for s, k in sorted(by_seg)]
        md += _md_table(["segment", *GROUPS], rows)
        notes = self._notes()
        if notes:
            md += [""] + [f"- {n.removeprefix('note: ')}" for n in notes]
        return "\n".join(md) + "\n"


def _md_table(columns: list[str], rows: list[list[str]]) -> list[str]:
    def cell(s: str) -> str:
        return s.replace("|", "\\|")
    return (["| " + " | ".join(cell(c) for c in columns) + " |", "|" + "---|" * len(columns)]
            + ["| " + " | ".join(cell(c) for c in r) + " |" for r in rows])


def _ranges(values: list[int]) -> str:
    return ", ".join(str(v) for v in values[:10]) + (" ..." if len(values) > 10 else "")


def rerun(path: str | Path, planner: str | None = None, progress: TextIO | None = sys.stderr,
          avatar: str = "") -> RerunReport:
    """Re-run the recorded inputs of `path` through fresh planners (`planner`: a
    registry name; None: the one each group's node used) and compare their answers.

    Each group runs in a fresh process of its own, as in the graph: in one shared
    process the planners' results depend on what ran there before (measured: after
    the waist's calls, the right arm's answers on scene C changed from segment 5 on),
    while each group alone reproduces its node's answers bit for bit.
    Raises BagError (not a pipeline run, a worker died) or the registry's errors
    (unknown planner). `avatar`: whose calls, in a log of several avatars."""
    run = read_run(path, avatar)
    info = run.info
    recorded = {g: run.node_params.get(g, {}).get("planner", info.planner) for g in GROUPS}
    seeds = {g: int(run.node_params.get(g, {}).get("seed", info.seed)) for g in GROUPS}
    if planner is not None:
        registry.create(planner)   # an unknown name fails here, not in three workers
    t0 = time.perf_counter()
    workers = {g: subprocess.Popen([sys.executable, "-m", "ctroad.bag.rerun", str(path), g, planner or recorded[g],
                                    str(seeds[g]), avatar], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
               for g in GROUPS}
    per_call = {(c.group, c.segment, c.attempt): i for i, c in enumerate(run.calls)}
    bar = progress_bar(len(run.calls), "rerun", unit="call", stream=progress, disable=progress is None)
    outcomes: list[Outcome] = []
    try:
        for g, proc in workers.items():
            out, err = proc.communicate()
            if proc.returncode != 0:
                raise BagError(f"re-running {g} failed (exit {proc.returncode}): {err.strip()[-2000:]}")
            outcomes += [Outcome(**o) for o in json.loads(out)]
            bar.update(len(outcomes) - bar.n)
    finally:
        bar.close()
        for proc in workers.values():   # on an error, no worker is left running
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    outcomes.sort(key=lambda o: per_call[(o.group, o.segment, o.attempt)])
    called = {(c.group, c.segment, c.attempt) for c in run.calls}
    not_replayed = {g: sorted({s for s, k in run.answers[g] if (g, s, k) not in called}) for g in GROUPS}
    return RerunReport(Path(path), info, recorded, planner or ", ".join(sorted(set(recorded.values()))),
                       seeds, outcomes, not_replayed, run.duplicates, time.perf_counter() - t0)


def rerun_group(path: str | Path, group: str, planner: str, seed: int, avatar: str = "") -> list[Outcome]:
    """One group's calls through a fresh planner, in this process (a worker of `rerun`)."""
    run = read_run(path, avatar)
    info = run.info
    # The node's own overrides text when recorded; else playback's full parameter set.
    overrides = run.node_params[group].get("params", "") if group in run.node_params else info.params_json
    with tempfile.TemporaryDirectory(prefix="ctroad-rerun-") as tmp:
        world = World.build(str(scene_file(info, tmp)), overrides, avatar=avatar)
    core = GroupPlanner(group, world.checker, world.params, registry.create(planner), seed=seed,
                        library=world.library, yields_to=world.yields_to)
    return [_replay(core, c, planner, run.answers[group].get((c.segment, c.attempt))) for c in run.calls
            if c.group == group]


def _replay(core: GroupPlanner, call: GroupCall, planner_name: str, rec: GroupPlan | None) -> Outcome:
    """One call, planned exactly as LocalPlannerNode plans it."""
    try:
        result = plan_group(core, call)
    except Exception as exc:  # a planner that raises is what a regression run must report, not die on
        return Outcome(call.group, call.segment, "failed", [f"{type(exc).__name__}: {exc}"],
                       recorded_success=None if rec is None else rec.success, attempt=call.attempt)
    new = group_message(call.segment, call.group, planner_name, result, len(core.skeleton.groups[call.group]),
                        call.attempt)
    return compare(call.group, call.segment, rec, new, call.attempt)


def write_report(report: RerunReport, out: str | Path) -> Path:
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(report.markdown())
    return out


__all__ = ["RecordedRun", "Outcome", "RerunReport", "read_run", "compare", "rerun", "rerun_group",
           "write_report"]


def _worker_main(argv: list[str]) -> int:
    """``python -m ctroad.bag.rerun FILE GROUP PLANNER SEED [AVATAR]``: one group's outcomes as JSON."""
    path, group, planner, seed, *avatar = argv
    json.dump([asdict(o) for o in rerun_group(path, group, planner, int(seed), *avatar)], sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(_worker_main(sys.argv[1:]))
