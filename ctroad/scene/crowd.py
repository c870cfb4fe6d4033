"""Crowd scenes: seeded layouts of 1 to 64 avatars in three kinds of busy place.

    ctroad scene generate crowd-plaza --avatars 16 --seed 2 --out plaza.yaml
    ctroad scene generate crowd --avatars 8 --seed 4      # the kind from the seed

Each kind is a unit of a busy place, repeated as the crowd grows: N avatars are spread
evenly over as many units as they need (:func:`spread`), so the crowd's density is
that of one unit whatever N is, and the finish lines stay 7-10 m away.

- plaza: blocks of six lanes 1.6-1.9 m apart across a paved square 5-6 m deep, with
  tables and posts between the lanes; two lanes of each three carry walkers north
  and south, the third a walker crossing the others diagonally (two of them crossing
  in an X); up to 10 avatars a block, blocks in a grid.
- corridor: corridors 1.8-2.4 m wide side by side, radiators and shelves on their
  walls; up to three avatars walk each way, one behind the other, on their right
  half, 0.3 m or more off the middle line.
- junction: squares 4-5 m wide where four streets meet between buildings; from each
  street up to two avatars, one behind the other on their right, cross to the
  opposite street; squares in a grid of city blocks.

Everyone starts on open ground and walks straight ahead to a finish line past the busy
part, where it stands (a run's avatar stands where it finished). No two avatars start
or finish within :data:`SPOT_GAP_M` of each other's start or finish, so nobody starts
touching anybody and nobody finishes in another's way. Layouts are in the world's
frame (``station`` is z, ``lateral`` x: the frame of a walk with yaw 0).
"""
from __future__ import annotations

import math

import numpy as np

from ctroad import CtroadError
from ctroad.scene.layout import Layout, box, post

#: The most avatars a crowd scene holds.
MAX_AVATARS = 64
#: Avatars of a crowd scene when none are asked for.
DEFAULT_AVATARS = 8
#: Every avatar's walk to its finish line (m).
FINISH_M = (7.0, 10.0)
#: Least distance (m, root to root) between one avatar's start or finish and another's.
SPOT_GAP_M = 0.9
#: The kinds, in the order ``crowd``'s seeds take them.
KINDS = ("plaza", "corridor", "junction")
#: Avatars one unit of each kind holds.
CAPACITY = {"plaza": 10, "corridor": 6, "junction": 8}


def check_avatars(value) -> int:
    """An avatar count from the command line or a caller, as an int.

    Raises:
        CtroadError: not an integer from 1 to :data:`MAX_AVATARS`.
    """
    try:
        n = int(str(value).strip())
    except ValueError:
        n = None
    if n is None or not 1 <= n <= MAX_AVATARS:
        raise CtroadError(f"--avatars: expected an integer from 1 to {MAX_AVATARS}, got {value!r}")
    return n


def kind_of(seed: int) -> str:
    """The kind ``crowd`` lays out for `seed`: the kinds in turn, so that any three
    seeds in a row give one of each (ten seeds: 4 plazas, 3 corridors, 3 junctions)."""
    return KINDS[seed % len(KINDS)]


def spread(n: int, units: int) -> list[int]:
    """`n` avatars over `units` units as evenly as can be: (units,) counts, larger first."""
    return [n // units + (i < n % units) for i in range(units)]


def grid(units: int) -> tuple[int, int]:
    """Columns and rows of a grid of at least `units` cells, at most twice as wide as
    deep: the fewest cells left empty (a place with a corner missing is as dense as a
    full one, an empty cell inside its bounds is not), then the squarest."""
    shapes = [(math.ceil(units / rows), rows) for rows in range(1, units + 1)]
    fits = [(c, r) for c, r in shapes if r <= c <= 2 * r]     # never empty: r = floor(sqrt(units)) fits
    return min(fits, key=lambda cr: (cr[0] * cr[1], cr[0] - cr[1]))


def _course(x: float, z: float, yaw_deg: float, distance: float) -> dict:
    return {"station": float(z), "lateral": float(x), "yaw_deg": float(yaw_deg), "finish_distance": float(distance)}


def _towards(start, end) -> dict:
    """The course from `start` (x, z) straight to `end`."""
    dx, dz = end[0] - start[0], end[1] - start[1]
    return _course(start[0], start[1], math.degrees(math.atan2(dx, dz)), math.hypot(dx, dz))


def _named(courses: list[dict]) -> list[dict]:
    return [{"name": f"a{i}", **c} for i, c in enumerate(courses)]


# -- plaza -------------------------------------------------------------------------------

#: A plaza block's six lanes, west to east: D crosses diagonally, N walks north, S south.
_PLAZA_LANES = "DNSDNS"
#: Which (lane, row) a block fills first: the walkers that meet come first, so that two
#: avatars pass each other and a third crosses them.
_PLAZA_ORDER = ((1, 0), (2, 0), (0, 0), (3, 0), (4, 0), (5, 0), (1, 1), (2, 1), (4, 1), (5, 1))


def plaza(rng: np.random.Generator, n: int) -> Layout:
    """A paved plaza crossed by `n` avatars north, south and diagonally, tables and posts
    between their lanes (see the module's docstring)."""
    w = float(rng.uniform(1.6, 1.9))          # lane spacing
    depth = float(rng.uniform(5.0, 6.0))      # the furnished part, south to north
    front, gap = 0.7, float(rng.uniform(1.4, 1.7))   # where the rows stand off it
    blocks = math.ceil(n / CAPACITY["plaza"])
    cols, rows = grid(blocks)
    pitch_x, pitch_z = 6 * w, depth + 2 * (front + gap) + 1.4
    courses, obstacles = [], []
    for b, count in enumerate(spread(n, blocks)):
        x0, z0 = (b % cols - (cols - 1) / 2) * pitch_x, (b // cols - (rows - 1) / 2) * pitch_z
        lanes = x0 + (np.arange(6) - 2.5) * w
        south, north = z0 - depth / 2 - front, z0 + depth / 2 + front
        for lane, row in _PLAZA_ORDER[:count]:
            x = lanes[lane] + float(rng.uniform(-0.1, 0.1))
            shift = float(rng.uniform(-0.1, 0.1))
            kind = _PLAZA_LANES[lane]
            if kind == "N":
                courses.append(_course(x, south - row * gap + shift, 0.0, depth + 2 * front + gap))
            elif kind == "S":
                courses.append(_course(x, north + row * gap + shift, 180.0, depth + 2 * front + gap))
            else:   # lane 0 crosses to lane 3's north end, lane 3 to lane 0's
                to = lanes[3 - lane] + float(rng.uniform(-0.1, 0.1))
                courses.append(_towards((x, south + shift), (to, north + float(rng.uniform(-0.1, 0.1)))))
        obstacles += _plaza_furniture(rng, f"b{b}_", lanes, z0, depth, w)
    return Layout(f"a plaza with tables and posts, {n} avatar{'s' * (n > 1)} crossing it north, south and "
                  f"diagonally ({blocks} block{'s' * (blocks > 1)} of six lanes)", 0.0, 0.0, obstacles,
                  avatars=_named(courses))


def _plaza_furniture(rng: np.random.Generator, tag: str, lanes: np.ndarray, z0: float, depth: float,
                     w: float) -> list[dict]:
    """Tables and posts between a block's lanes, 1.2 m or more apart (edge to edge
    0.4 m or more), none reaching within 0.32 m of a lane's middle (a walker starts
    within 0.1 m of it): a walker in its lane passes them within its hands' reach."""
    reach = w / 2 - 0.32                      # the most a thing may reach from between two lanes
    placed: list[tuple[float, float, float]] = []   # x, z, radius on the ground
    out = []
    for i in range(int(rng.integers(4, 8))):
        for _ in range(40):                   # a few tries to find it room
            x = float((lanes[0] + lanes[1]) / 2 + rng.integers(0, 5) * w)
            z = float(z0 + rng.uniform(-depth / 2 + 0.5, depth / 2 - 0.5))
            kind = rng.choice(["round", "square", "post", "bollard"])
            if kind == "round":
                r = float(rng.uniform(0.3, min(0.42, reach)))
                entry = post(f"{tag}table_{i}", z, x, 0.375, r, 0.75)
            elif kind == "square":
                side = float(rng.uniform(0.6, min(0.8, 2 * reach)))
                r = side / math.sqrt(2)
                entry = box(f"{tag}table_{i}", z, x, 0.375, (side, 0.75, side))
            elif kind == "post":              # a lamp post
                r = float(rng.uniform(0.05, 0.09))
                entry = post(f"{tag}post_{i}", z, x, 1.5, r, 3.0)
            else:                             # a bollard at the hands' height
                r = float(rng.uniform(0.08, 0.14))
                entry = post(f"{tag}bollard_{i}", z, x, 0.45, r, 0.9)
            if all(math.hypot(x - px, z - pz) >= max(1.2, r + pr + 0.4) for px, pz, pr in placed):
                placed.append((x, z, r))
                out.append(entry)
                break
    return out


# -- corridor ----------------------------------------------------------------------------

def corridor(rng: np.random.Generator, n: int) -> Layout:
    """Corridors side by side, two-way traffic in each: up to three avatars a way, one
    behind the other, on their right half (see the module's docstring)."""
    rows, gap = 3, float(rng.uniform(1.4, 1.7))
    walk = float(rng.uniform(7.2, 8.4))
    margin, wall = 0.6, 0.2
    # The two ways' rows are staggered by half a gap: where one way starts the other
    # finishes, on the other half, never level with it.
    length = 2 * margin + gap / 2 + (rows - 1) * gap + walk
    units = math.ceil(n / CAPACITY["corridor"])
    widths = [float(rng.uniform(1.8, 2.4)) for _ in range(units)]
    # Along x: a wall, a corridor, a wall, ..., a wall (their middles), centred on x = 0.
    walls = np.cumsum([0.0] + [width + wall for width in widths])
    walls -= walls[-1] / 2
    centres = walls[:-1] + (wall + np.array(widths)) / 2
    obstacles = [box(f"wall_{i}", length / 2, float(x), 1.25, (wall, 2.5, length)) for i, x in enumerate(walls)]
    courses = []
    for c, (count, width, xc) in enumerate(zip(spread(n, units), widths, centres.tolist())):
        widest = width / 2 - 0.45              # the most a walker keeps off the middle line
        for k in range(count):
            row = rows - 1 - k // 2            # the front rows (nearest the other way) first
            off = float(rng.uniform(0.3, widest))
            if k % 2 == 0:                     # north, on its right (x < the middle line)
                courses.append(_course(xc - off, margin + row * gap, 0.0, walk))
            else:                              # south, on its right
                courses.append(_course(xc + off, margin + gap / 2 + (rows - 1 - row) * gap + walk, 180.0, walk))
        obstacles += _corridor_fixtures(rng, f"c{c}_", xc, width, length)
    return Layout(f"{units} corridor{'s' * (units > 1)} side by side, {n} avatar{'s' * (n > 1)} walking both ways",
                  0.0, 0.0, obstacles, avatars=_named(courses))


def _corridor_fixtures(rng: np.random.Generator, tag: str, xc: float, width: float, length: float) -> list[dict]:
    """A radiator or a shelf or two on a corridor's walls, at the hands' or elbows'
    height, no deeper than 0.15 m (a walker's shoulders pass clear of them)."""
    out = []
    spots = rng.permutation(np.linspace(2.0, length - 2.0, 4))
    for i, z in enumerate(spots[: int(rng.integers(1, 3))]):
        side = 1.0 if rng.random() < 0.5 else -1.0
        depth = float(rng.uniform(0.08, 0.15))
        x = xc + side * (width / 2 - depth / 2)
        if rng.random() < 0.5:
            out.append(box(f"{tag}radiator_{i}", float(z), x, 0.45, (depth, 0.6, float(rng.uniform(0.8, 1.2)))))
        else:
            out.append(box(f"{tag}shelf_{i}", float(z), x, float(rng.uniform(0.9, 1.3)),
                            (depth, 0.04, float(rng.uniform(0.6, 1.0)))))
    return out


# -- junction ----------------------------------------------------------------------------

#: A square's four streams in the order they fill: from the south, west, north, east
#: (the heading, degrees), front rows first.
_JUNCTION_SIDES = (0.0, 90.0, 180.0, 270.0)


def junction(rng: np.random.Generator, n: int) -> Layout:
    """Squares where four streets meet, an avatar or two from each street crossing to
    the opposite one (see the module's docstring)."""
    side = float(rng.uniform(4.0, 5.0))       # the square's side and the streets' width
    gap = float(rng.uniform(1.4, 1.7))        # one behind the other
    ahead = float(rng.uniform(0.8, 1.2))      # the front row's start before the square
    past = 0.8                                # the back row's finish past it
    walk = ahead + gap + side + past
    # A street between two squares holds one square's finishers and the next one's starters.
    block = ahead + past + 2 * gap + float(rng.uniform(1.3, 2.0))
    pitch = side + block
    units = math.ceil(n / CAPACITY["junction"])
    cols, rows = grid(units)
    obstacles = []
    for i in range(-1, cols):
        for j in range(-1, rows):
            cx, cz = (i + 0.5 - (cols - 1) / 2) * pitch, (j + 0.5 - (rows - 1) / 2) * pitch
            obstacles.append(box(f"building_{i + 1}_{j + 1}", cz, cx, 1.5, (block, 3.0, block)))
    courses = []
    for u, count in enumerate(spread(n, units)):
        centre = np.array([(u % cols - (cols - 1) / 2) * pitch, (u // cols - (rows - 1) / 2) * pitch])
        for k in range(count):
            yaw = math.radians(_JUNCTION_SIDES[k % 4])
            row = k // 4
            heading = np.array([math.sin(yaw), math.cos(yaw)])
            right = np.array([-math.cos(yaw), math.sin(yaw)])
            back = side / 2 + ahead + row * gap + float(rng.uniform(-0.1, 0.1))
            start = centre - back * heading + float(rng.uniform(0.6, side / 2 - 0.55)) * right
            courses.append(_course(start[0], start[1], _JUNCTION_SIDES[k % 4], walk))
    return Layout(f"{units} square{'s' * (units > 1)} of a grid of streets, {n} avatar{'s' * (n > 1)} crossing each "
                  f"from four sides", 0.0, 0.0, obstacles, avatars=_named(courses))


MAKERS = {"plaza": plaza, "corridor": corridor, "junction": junction}


def layout(kind: str, rng: np.random.Generator, n: int, seed: int) -> Layout:
    """`n` avatars' layout of `kind` (one of :data:`KINDS`, or ``crowd``: the kind of
    `seed`, :func:`kind_of`), drawn from `rng`."""
    return MAKERS[kind_of(seed) if kind == "crowd" else kind](rng, n)

