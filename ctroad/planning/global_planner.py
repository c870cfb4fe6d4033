"""The global planner: a root path for the torso's footprint, timed at walking speed.

The user's command says forward, backward or stop (and a turn rate). Walking
without turning, the planner follows a *lane* kept by the caller: a line through a
point along a heading, or the scene's route (:class:`~ctroad.scene.route.Route`, a
course with rounded corners). It plans the lateral offset from the lane over
stations ``ds`` apart (in arc length) up to ``horizon_m`` ahead, by dynamic
programming on a lattice. The cost pulls the path back onto the lane and penalises
swerving; a cell is usable only where the pelvis, the boxes that hold the legs at
every phase of their cycle and the upright torso clear every obstacle by
``footprint_margin_m``.
So the path is straight (or follows the route's curve) where the torso fits and goes
around what it cannot pass, as the paper asks. Turning, the path is an arc at the
commanded rate; where that arc is blocked, the nearest rate on either side whose
arc is clear (a fan of headings around the commanded one).

The path is then timed: the root is at arc length ``v (t_i - t_0)`` at each
requested key-frame time ``t_i``; the walked distance (which the legs and the
arm swing are phase-locked to) grows forwards and shrinks backwards.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ctroad.collision.checker import CollisionChecker
from ctroad.collision.others import PAD_M, ROOT_ROOM_M, planned_around, right_of_way
from ctroad.params import Params
from ctroad.planning.lattice import first_row, next_row, whole_lattice
from ctroad.planning.root_timing import time_profile
from ctroad.scene.route import Route, left_of

#: Turn-rate offsets (rad/s) tried, nearest first, when the commanded arc is blocked.
TURN_FAN = tuple(sign * k * 0.15 for k in range(1, 8) for sign in (1, -1))

SHORT = "path shorter than the segment"

#: Speeds (fractions of the commanded one) tried when the way on is blocked by
#: something moving, before standing still to let it pass.
SLOWER = (0.5, 0.25, 0.1)
#: How far the root turns from the lane's heading towards the path's, tried in turn
#: until the turned footprint clears the scene (:meth:`GlobalPlanner._faced_clear`).
FACING = (1.0, 0.5, 0.0)
#: How far (rad) a key frame may face off the lane's heading with its footprint taken
#: as the cells' (cleared facing along the lane).
FACING_TOL = 0.02
#: Instants a key-frame interval the turned footprint is checked at (the root turns up
#: to about 0.1 rad between two of them).
FACING_STEPS = 8
#: How far right of the lane's middle (m) the root keeps while another avatar ahead faces
#: the other way (:meth:`GlobalPlanner._keep_side`).
KEEP_SIDE_M = 0.3
#: How long (s) the end of a root path must stay clear of moving obstacles, and by how
#: much (m, from the torso: the arms' reach), should the avatar have to stand there.
STAND_S = 2.0
ARM_REACH_M = 0.12
#: A root plan's reason starts with this when it slowed or stood for something moving.
WAITED = "waited for a moving obstacle"

#: Lattice cells this close to a corner's centre (as a fraction of its radius), on its
#: inside, are never used: there the lateral lines of neighbouring stations cross.
INSIDE_CORNER = 0.9


@dataclass(frozen=True)
class Command:
    """What the user asks: speed as a fraction of walking speed (-1 … 1), turn rate (rad/s)."""

    speed: float = 0.0
    turn: float = 0.0

    @property
    def direction(self) -> int:
        return int(np.sign(self.speed)) if abs(self.speed) > 1e-9 else 0


@dataclass(frozen=True)
class Lane:
    """What the root keeps to while the user holds a direction: the line through
    `origin` along `yaw`, or, with a `route`, that route (which starts at `origin`
    facing `yaw`). Stations along it are arc lengths from `origin`."""

    origin: np.ndarray  # (2,) x, z
    yaw: float
    route: Route | None = None

    @classmethod
    def of_scene(cls, scene) -> "Lane":
        """The lane a pass test starts on: the scene's route, or straight ahead."""
        return cls(scene.start[:2].copy(), float(scene.start[2]), scene.route)

    # Made once per lane (a frozen dataclass's cached properties go straight into its
    # __dict__): the global planner asks for them several times a call.
    @cached_property
    def ahead(self) -> np.ndarray:
        return np.array([np.sin(self.yaw), np.cos(self.yaw)])

    @cached_property
    def left(self) -> np.ndarray:
        u = self.ahead
        return np.array([u[1], -u[0]])

    @cached_property
    def key(self) -> tuple:
        """Identifies the lane's geometry (for caching lattice cells)."""
        base = (round(self.origin[0], 6), round(self.origin[1], 6), round(self.yaw, 6))
        return base if self.route is None else base + self.route.key

    def coords(self, xz: np.ndarray) -> tuple[float, float]:
        """(station, lateral offset) of a ground point."""
        if self.route is not None:
            return self.route.project(xz)
        rel = np.asarray(xz) - self.origin
        return float(rel @ self.ahead), float(rel @ self.left)

    def frame(self, a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """At stations a (n,): centre points (n, 2), left normals (n, 2), headings (n,),
        signed curvatures (n,)."""
        a = np.asarray(a, float)
        if self.route is None:
            n = len(a)
            return (self.origin + a[:, None] * self.ahead, np.broadcast_to(self.left, (n, 2)),
                    np.full(n, self.yaw), np.zeros(n))
        pts, yaw, curv = self.route.frame(a)
        return pts, left_of(yaw), yaw, curv


def _on_grid(x: float, step: float) -> float:
    """``np.round(x / step) * step`` for one float: round() rounds half to even as
    np.round does, and a value that rounds to zero keeps its sign, as np.round's does."""
    q = x / step
    r = round(q)
    return r * step if r else math.copysign(0.0, q) * step


@dataclass
class RootPlan:
    success: bool
    poses: np.ndarray | None = None      # (n+1, 3) x, z, yaw at each key-frame time
    distances: np.ndarray | None = None  # (n+1,) signed distance walked
    reason: str = ""
    checks: int = 0
    elapsed_s: float = 0.0               # the planner's own time on it


class GlobalPlanner:
    def __init__(self, checker: CollisionChecker, params: Params, *, ds: float = 0.1, dl: float = 0.05,
                 max_slope: float = 0.5, yields_to: tuple[str, ...] = ()):
        self.checker = checker
        self.params = params
        self.yields_to = right_of_way(yields_to, params)
        self.ds = ds
        self.dl = dl
        self.max_slope = max_slope  # lateral m per forward m
        self._cells: dict[tuple, bool] = {}
        self._t0, self._v, self._a0 = 0.0, 0.0, 0.0   # the segment's clock: when the root is where
        # this call's other avatars: planned around (with room for two upper bodies), and
        # what may come at the root (_safe_to_stand); whether anything moves at all
        self._movers = self._coming = checker.movers(())
        self._moving = bool(checker.moving)
        self._keep = 0.0   # the lateral offset the lane's cost is least at: 0, or KEEP_SIDE_M to the right
        self._lane_windows = None   # where others move: this lane's windows, one a station (_station_windows)
        # the compiled timing loads now, not in the first call
        time_profile(np.array([[0.0, 0.0], [0.0, 1.0]]), np.zeros(2), np.array([0.0, 1.0]), np.zeros(2), np.zeros(1),
                     1.0, 1, 1.0, np.zeros(3), np.empty((1, 3)))

    def plan(self, start: np.ndarray, start_distance: float, lane: Lane, command: Command,
             times_s: np.ndarray, others: tuple = ()) -> RootPlan:
        """start: (3,) root pose at times_s[0]; times_s: (n+1,) key-frame times (s);
        others: the other avatars' tracks (moving obstacles to plan around). Where
        obstacles move and the way on is blocked, the root walks slower or waits where
        it is (:meth:`_yield`)."""
        # Other avatars: walking on (those with the right of way) or as committed, then
        # standing (those that give way: planned_around), with room for two upper bodies;
        # the same is what may come where the segment ends.
        around = planned_around(others, self.yields_to)
        self._movers = self._coming = self.checker.movers(around, pad=PAD_M + ROOT_ROOM_M)
        self._moving = bool(self.checker.moving) or bool(others)
        self._keep = self._keep_side(start, lane, command, others)
        checks0 = self.checker.checks["root"]
        times_s = np.asarray(times_s, dtype=float)
        if command.direction == 0:
            poses = np.repeat(np.asarray(start, float)[None, :], len(times_s), axis=0)
            return RootPlan(True, poses, np.full(len(times_s), start_distance))
        plan = self._walk(start, start_distance, lane, command, times_s)
        if self._moving:
            if plan.success and not self._safe_to_stand(plan.poses[-1], float(times_s[-1])):
                plan = RootPlan(False, reason="the segment ends where something moving will come")
            if not plan.success:
                plan = self._yield(start, start_distance, lane, command, times_s, plan)
        plan.checks = self.checker.checks["root"] - checks0
        return plan

    def _walk(self, start, start_distance, lane: Lane, command: Command, times_s: np.ndarray) -> RootPlan:
        v = self.params.walk_speed * abs(command.speed)
        arc = v * (times_s - times_s[0])
        self._t0, self._v = float(times_s[0]), v
        if abs(command.turn) > 1e-9:
            return self._arc(start, start_distance, command, times_s, arc)
        plan = self._lane(start, start_distance, lane, command.direction, arc)
        # On the inside of a route's corner a path is shorter than the stations it
        # spans: plan over more stations until it covers the segment.
        reach = 1.0
        for _ in range(3):
            if plan.success or plan.reason != SHORT or lane.route is None:
                break
            reach *= 1.5
            plan = self._lane(start, start_distance, lane, command.direction, arc, reach=reach)
        return plan

    def _yield(self, start, start_distance, lane: Lane, command: Command, times_s: np.ndarray,
               blocked: RootPlan) -> RootPlan:
        """The way on is blocked (by something moving, it may clear): walk at a
        fraction of the speed (:data:`SLOWER`) if that lets the moving things pass
        first, or else stand where the root is if nothing hits it there meanwhile."""
        for fraction in SLOWER:
            slow = Command(command.speed * fraction, command.turn)
            plan = self._walk(start, start_distance, lane, slow, times_s)
            if plan.success and self._safe_to_stand(plan.poses[-1], float(times_s[-1])):
                plan.reason = f"{WAITED}: slowed to {fraction:g} of the speed"
                return plan
        here = np.asarray(start, float)[None, :]
        spans = np.column_stack([times_s[:-1], times_s[1:]])
        if self._clear_over(np.repeat(here, len(spans), axis=0), spans, self.params.footprint_margin_m) \
                and self._safe_to_stand(here[0], float(times_s[-1])):
            return RootPlan(True, np.repeat(here, len(times_s), axis=0), np.full(len(times_s), start_distance),
                            reason=f"{WAITED}: standing")
        return blocked

    def _keep_side(self, start: np.ndarray, lane: Lane, command: Command, others) -> float:
        """Where on the lane to walk: on its middle, or :data:`KEEP_SIDE_M` to the right
        while another avatar ahead (within twice the horizon, beside the lane) faces the
        other way, moving or not (as people pass in a corridor: both keep right, so
        neither has to make all the room)."""
        if command.direction <= 0 or abs(command.turn) > 1e-9 or not others:
            return 0.0
        a0 = lane.coords(np.asarray(start[:2], float))[0]
        for track in others:
            a, l = lane.coords(track.q[0, :2])
            if not (a0 < a < a0 + 2 * self.params.horizon_m and abs(l) < self.params.lateral_range_m):
                continue
            heading = lane.frame(np.array([a]))[2][0]
            if math.cos(float(track.q[0, 2]) - heading) < -0.5:
                return self._room_to_keep(lane, a0, -KEEP_SIDE_M)
        return 0.0

    def _room_to_keep(self, lane: Lane, a0: float, keep: float) -> float:
        """`keep`, or less of it (half, then none) where the static scene leaves no room
        there for the shoulders beside the torso over the horizon ahead: keeping right in
        a corridor's right half would walk the shoulders into its wall."""
        a = a0 + self.ds * np.arange(1, int(round(self.params.horizon_m / self.ds)) + 1)
        centre, left, yaw, _ = lane.frame(a)
        margin = self.params.footprint_margin_m + self.checker.overhang()
        static = self.checker.static_only()
        for side in (keep, keep / 2):
            poses = np.column_stack([centre + side * left, yaw])
            if static.root_clear(poses, margin=margin).all():
                return side
        return 0.0

    # -- walking along the lane ---------------------------------------------------------
    def _lane(self, start, start_distance, lane: Lane, sign: int, arc: np.ndarray, reach: float = 1.0) -> RootPlan:
        """reach: stations over `reach` times the horizon (or the segment, if longer)."""
        p = self.params
        a0, l0 = lane.coords(np.asarray(start[:2], float))
        self._a0 = a0
        stations = int(np.ceil(max(p.horizon_m, arc[-1] + self.ds) * reach / self.ds))
        # Stations sit on a grid along the lane, so cached cells are exact.
        first = (np.floor(a0 / self.ds + 1e-9) + 1) if sign > 0 else (np.ceil(a0 / self.ds - 1e-9) - 1)
        grid_a = (first + sign * np.arange(stations)) * self.ds
        keep = self._keep
        self._lane_windows = self._station_windows(lane, grid_a, l0) if self._movers and self._v > 0 else None
        straight = self._straight(lane, l0, grid_a, keep)
        if straight is not None:
            return self._timed(start, start_distance, lane, sign, a0, l0, grid_a, straight, arc)
        lateral = np.arange(-round(p.lateral_range_m / self.dl), round(p.lateral_range_m / self.dl) + 1) * self.dl
        step = int(np.floor(self.max_slope * self.ds / self.dl + 1e-9))
        back = np.zeros((stations, len(lateral)), dtype=np.int64)
        cost = np.empty(len(lateral))
        needed = int(np.ceil(arc[-1] / self.ds))
        if self._moving and self._v > 0:
            # every station's row at its own time, in one batch: the cells the lattice can
            # reach from l0 by then (one slope's step a station), the others not free
            reach = np.abs(lateral[None, :] - l0) <= (np.arange(1, stations + 1) * self.max_slope * self.ds
                                                       + 1e-9)[:, None]
            k, j = np.nonzero(reach)
            rows = np.zeros((stations, len(lateral)), bool)
            rows[k, j] = self._free_cells(lane, grid_a[k], lateral[j])
            reached = whole_lattice(rows, lateral, float(l0), float(keep), self.ds, self.dl, self.max_slope, step,
                                    back, cost)
        else:
            reached, new, arg = stations, np.empty(len(lateral)), np.empty(len(lateral), np.int64)
            for k in range(stations):
                free = self._free_row(lane, grid_a[k], lateral)
                if k == 0:
                    first_row(free, lateral, float(l0), float(keep), self.ds, self.max_slope, new)
                    back[0] = -1
                else:
                    next_row(cost, free, lateral, float(keep), self.ds, self.dl, step, new, arg)
                    back[k] = arg
                if not np.isfinite(new).any():
                    reached = k
                    break
                cost[:] = new
        if reached < stations:
            if reached + 1 <= needed + 1:
                return RootPlan(False, reason=f"no way past {abs(grid_a[reached] - a0):.2f} m ahead")
            stations = reached
        # Trace back the cheapest lateral profile.
        j = int(np.argmin(cost))
        profile = np.empty(stations)
        for k in range(stations, 0, -1):
            profile[k - 1] = lateral[j]
            j = back[k - 1][j] if k > 1 else j
        return self._timed(start, start_distance, lane, sign, a0, l0, grid_a[:stations], profile, arc)

    def _straight(self, lane: Lane, l0: float, grid_a: np.ndarray, keep: float = 0.0) -> np.ndarray | None:
        """The lateral profile that heads back onto the lane (or to the side it keeps
        to) as fast as allowed and then keeps to it, if every cell of it is free (the
        common case: no DP needed)."""
        # in Python floats, the same operations in the same order (a few stations: numpy's
        # per-call cost was most of it)
        gap, dl = abs(l0 - keep), self.dl
        side = 0.0 if l0 == keep else math.copysign(1.0, l0 - keep)
        profile = np.array([_on_grid(keep + side * max(gap - k * self.max_slope * self.ds, 0.0), dl)
                            for k in range(1, len(grid_a) + 1)])
        return profile if self._all_free(lane, grid_a, profile) else None

    def _all_free(self, lane: Lane, a: np.ndarray, lateral: np.ndarray) -> bool:
        """Whether the cells (a[i], lateral[i]), one per station, are all free: the
        cached ones looked up and the rest checked in one batch (the straight path is
        asked for on every call, and a call finds a few new stations ahead of the last)."""
        if self._moving and self._v > 0:
            # each station is checked at its own time (:meth:`_free_cells`)
            return bool(self._free_cells(lane, a, lateral).all())
        base = lane.key
        ds, dl = self.ds, self.dl   # round() rounds half to even, as np.rint does
        keys = [base + (round(s / ds), round(l / dl)) for s, l in zip(a.tolist(), lateral.tolist())]
        known = [self._cells.get(k) for k in keys]
        if False in known:
            return False
        todo = [i for i, hit in enumerate(known) if hit is None]
        if not todo:
            return True
        return bool(self._check_cells(lane, a[todo], lateral[todo], [keys[i] for i in todo]).all())

    def _station_windows(self, lane: Lane, grid_a: np.ndarray, l0: float) -> tuple:
        """Where other avatars move: the lane's windows of time, one a station (the root
        there about |a - a0| / v after the segment starts, give or take a key-frame
        interval), each with the region the lattice's cells at that station can reach:
        (the first station, spans (S, 2), the obstacles over them), made once for the
        straight path's cells and the lattice's."""
        p = self.params
        t = self._t0 + np.abs(grid_a - self._a0) / self._v
        half = p.t_interval_s
        spans = np.column_stack([t - half, t + half])
        band = (np.arange(1, len(grid_a) + 1) * self.max_slope * self.ds) + 1e-9
        lo_l = np.maximum(l0 - band, -p.lateral_range_m)
        hi_l = np.minimum(l0 + band, p.lateral_range_m)
        centre, left, _, _ = lane.frame(grid_a)
        ends = np.stack([centre + lo_l[:, None] * left, centre + hi_l[:, None] * left])   # (2, S, 2)
        radius, low, high = self.checker.footprint_extent
        wlo = np.column_stack([ends[..., 0].min(axis=0) - radius, np.full(len(grid_a), low),
                               ends[..., 1].min(axis=0) - radius])
        whi = np.column_stack([ends[..., 0].max(axis=0) + radius, np.full(len(grid_a), high),
                               ends[..., 1].max(axis=0) + radius])
        subset = self.checker.window_obstacles(wlo.min(axis=0).tolist(), whi.max(axis=0).tolist(), spans,
                                               self._movers, with_keys=False, window_lo=wlo, window_hi=whi)
        return float(grid_a[0]), spans, subset

    def _check_cells(self, lane: Lane, a: np.ndarray, offsets: np.ndarray, keys: list[tuple],
                     spans: np.ndarray | None = None, window: np.ndarray | None = None, subset=None) -> np.ndarray:
        """Whether the cells (a[i], offsets[i]) are free (the torso's footprint there, and
        not too near a corner's centre on its inside): (m,) bool, remembered under `keys`.
        Where things move, cell i is tested over the window spans[window[i]], the other
        avatars in it (`subset`: those windows' obstacles, when made already)."""
        centre, left, yaw, curv = lane.frame(a)
        pts = centre + offsets[:, None] * left
        poses = np.column_stack([pts, yaw])
        margin = self.params.footprint_margin_m
        if spans is None:
            free = self.checker.root_clear(poses, margin=margin)
        else:
            free = self.checker.root_clear(poses, margin=margin, spans=spans, window=window, movers=self._movers,
                                           subset=subset)
        free &= curv * offsets < INSIDE_CORNER
        if len(self._cells) > 200_000:  # bounded memory over a long walk
            self._cells.clear()
        self._cells.update(zip(keys, free.tolist()))
        return free

    def _timed(self, start, start_distance, lane: Lane, sign: int, a0: float, l0: float, grid_a: np.ndarray,
               profile: np.ndarray, arc: np.ndarray) -> RootPlan:
        """Time a lateral profile (one value per grid station) at walking speed."""
        profile = np.concatenate([[l0], profile])
        along = np.concatenate([[a0], grid_a])
        centre, left, lane_yaw, _ = lane.frame(along)
        pts = np.ascontiguousarray(centre + profile[:, None] * left)
        # Face along the path, smoothed over about half a metre so the body turns
        # gradually instead of snapping at every kink of the lattice path; but the cells
        # were cleared facing along the lane, and the footprint turned (its legs' boxes
        # reach half a metre ahead, to the toes) may not clear a wall beside a sidestep:
        # then the root turns half as far, or not at all (:meth:`_faced_clear`).
        width = max(1, int(round(0.25 / self.ds)))
        poses = np.empty((len(arc), 3))
        lane_yaw = np.ascontiguousarray(lane_yaw, float)
        arc = np.ascontiguousarray(arc, float)
        walked = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
        lane_at = np.interp(arc, walked, np.unwrap(lane_yaw))    # the lane's heading at each key frame
        for facing in FACING:
            if not time_profile(pts, profile, along, lane_yaw, arc, float(sign), width, facing, np.array(start, float),
                                poses):
                return RootPlan(False, reason=SHORT)
            if facing == FACING[-1] or self._faced_clear(poses, arc, lane_at):
                break
        return RootPlan(True, poses, start_distance + sign * arc)

    def _faced_clear(self, poses: np.ndarray, arc: np.ndarray, lane_yaw: np.ndarray) -> bool:
        """Whether the timed poses (n, 3), turned towards the path's heading, clear the
        scene where they face more than :data:`FACING_TOL` off the lane's heading there
        (lane_yaw (n,)): the cells were cleared facing along the lane. Checked at
        :data:`FACING_STEPS` instants a key-frame interval (playback turns the root
        linearly between key frames), each at its time where things move, with no margin
        (the footprint's boxes hold the legs and feet at every phase already; a margin
        there turned avatars away from walls their feet never came near). Other avatars
        are left to the guard and to their own planners: they move out of the way too."""
        off = np.abs(np.angle(np.exp(1j * (poses[1:, 2] - lane_yaw[1:]))))
        if not len(off) or float(off.max()) <= FACING_TOL or self._v <= 0:
            return True
        u = np.arange(1, FACING_STEPS + 1) / FACING_STEPS
        a = poses[:-1]
        b = poses[1:].copy()
        b[:, 2] = a[:, 2] + np.angle(np.exp(1j * (b[:, 2] - a[:, 2])))    # the short way round
        samples = (a[:, None, :] * (1 - u)[None, :, None] + b[:, None, :] * u[None, :, None]).reshape(-1, 3)
        margin = 0.0
        if not self.checker.moving:
            return bool(self.checker.root_clear(samples, margin=margin).all())
        t = self._t0 + arc / self._v
        times = (t[:-1, None] * (1 - u)[None, :] + t[1:, None] * u[None, :]).ravel()
        half = float(np.max(np.diff(times))) / 2
        return bool(self.checker.root_clear(samples, margin=margin, spans=np.column_stack([times - half, times + half]),
                                            window=np.arange(len(samples))).all())

    def _free_row(self, lane: Lane, a: float, lateral: np.ndarray) -> np.ndarray:
        """Which lateral cells at station `a` along the lane are free (cached per lane)."""
        key0 = lane.key + (round(a / self.ds),)
        out = np.empty(len(lateral), dtype=bool)
        todo = []
        for idx, l in enumerate(lateral):
            key = key0 + (round(l / self.dl),)
            hit = self._cells.get(key)
            if hit is None:
                todo.append((idx, key))
            else:
                out[idx] = hit
        if todo:
            offsets = np.array([lateral[idx] for idx, _ in todo])
            free = self._check_cells(lane, np.full(len(todo), a), offsets, [key for _, key in todo])
            out[[idx for idx, _ in todo]] = free
        return out

    def _free_cells(self, lane: Lane, a: np.ndarray, lateral: np.ndarray) -> np.ndarray:
        """Where things move: which cells (a[i], lateral[i]) are free, each at the time the
        root is at its station, in one batch. The root is at station a about |a - a0| / v
        after the segment starts; a cell must be free around then as the local planners
        will see it (a key frame is checked against the scene over a key-frame interval
        either side of it, :class:`SegmentContext`), and the upright torso must fit there."""
        a, lateral = np.asarray(a, float), np.asarray(lateral, float)
        t = self._t0 + np.abs(a - self._a0) / self._v
        half = self.params.t_interval_s
        if self._lane_windows is not None:
            # the other avatars' tracks change every call: nothing kept would be found again;
            # the lane's windows, one a station, were made once for all its cells
            first, spans, subset = self._lane_windows
            station = np.rint(np.abs(a - first) / self.ds).astype(np.int64)
            return self._check_cells(lane, a, lateral, [], spans, station, subset)
        ms = [round(x * 1000) for x in t.tolist()]
        keys = [lane.key + (round(s / self.ds), m, round(l / self.dl))
                for s, m, l in zip(a.tolist(), ms, lateral.tolist())]
        known = [self._cells.get(k) for k in keys]
        todo = [i for i, hit in enumerate(known) if hit is None]
        out = np.array([bool(k) for k in known])
        if todo:
            times, window = np.unique(t[todo], return_inverse=True)
            spans = np.column_stack([times - half, times + half])
            out[todo] = self._check_cells(lane, a[todo], lateral[todo], [keys[i] for i in todo], spans, window)
        return out

    # -- turning --------------------------------------------------------------------------
    def _arc(self, start, start_distance, command: Command, times_s, arc) -> RootPlan:
        """The arc at the commanded turn rate; if the torso cannot take it, the nearest
        rate on either side (:data:`TURN_FAN`) whose arc it can."""
        for offset in (0.0,) + TURN_FAN:
            poses = self._turning(start, command, times_s, arc, command.turn + offset)
            if poses is not None:
                return RootPlan(True, poses, start_distance + command.direction * arc,
                                reason="" if offset == 0.0 else f"turned {offset:+.2f} rad/s off the command")
        return RootPlan(False, reason="turning path blocked")

    def _safe_to_stand(self, pose: np.ndarray, t: float) -> bool:
        """Whether the avatar could stand at `pose` from time t for :data:`STAND_S`
        without anything moving coming within an arm's reach of its torso: a segment
        ends where the next one may not come in time, and playback then holds the last
        frame."""
        step = self.params.t_interval_s
        k = np.arange(int(round(STAND_S / step)))
        spans = np.column_stack([t + k * step, t + (k + 1) * step])
        clear = self.checker.moving_only().root_clear(np.repeat(pose[None], len(k), axis=0), margin=ARM_REACH_M,
                                                      spans=spans, window=k, movers=self._coming)
        return bool(clear.all())

    def _clear_over(self, poses: np.ndarray, spans: np.ndarray, margin: float) -> bool:
        """Whether the root clears the scene and the other avatars at each pose (m, 3)
        over its window spans[i] (m, 2), in one batch."""
        return bool(self.checker.root_clear(poses, margin=margin, spans=spans, window=np.arange(len(poses)),
                                            movers=self._movers).all())

    def _clear_on_time(self, poses: np.ndarray, times: np.ndarray) -> bool:
        """Whether the root clears the scene at each of these poses (m, 3), each at its
        time (m,) (give or take half a step, where things move)."""
        margin = self.params.footprint_margin_m
        if not self._moving:
            return bool(self.checker.root_clear(poses, margin=margin).all())
        half = float(np.max(np.diff(times))) / 2 if len(times) > 1 else 0.0
        return self._clear_over(poses, np.column_stack([times - half, times + half]), margin)

    def _turning(self, start, command: Command, times_s, arc, turn: float) -> np.ndarray | None:
        """Root poses at the key-frame times on the arc of rate `turn`, or None where
        the torso does not clear it (checked every 5 cm)."""
        dt = times_s - times_s[0]
        yaw = start[2] + turn * dt
        sign = command.direction
        # integrate the heading finely, then sample at the key-frame times
        fine_t = np.linspace(0, dt[-1], max(2, int(np.ceil(arc[-1] / 0.05)) + 1))
        fine_yaw = start[2] + turn * fine_t
        v = self.params.walk_speed * abs(command.speed) * sign
        dx = v * np.sin(fine_yaw)
        dz = v * np.cos(fine_yaw)
        step = np.diff(fine_t, prepend=0.0)
        fx = start[0] + np.cumsum(dx * step)
        fz = start[1] + np.cumsum(dz * step)
        poses_fine = np.column_stack([fx, fz, fine_yaw])
        if not self._clear_on_time(poses_fine, times_s[0] + fine_t):
            return None
        poses = np.column_stack([np.interp(dt, fine_t, fx), np.interp(dt, fine_t, fz), yaw])
        poses[0] = start
        return poses
