"""Several avatars in one world: each plans around the key frames the others have
committed (their tracks, as moving bodies), in process."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ctroad.cli.scene_check import torso_passes
from hypothesis import given, settings, strategies as st

from ctroad.collision.meter import AvatarContacts
from ctroad.collision.others import Track
from ctroad.collision.swept import TrackSweeper
from ctroad.datafile import DataFileError
from ctroad.scene.model import load_scene, scenes_dir
from ctroad.sim.runner import run_avatars, run_pass_test

from .conftest import write_yaml

CORRIDOR, CROSSING = scenes_dir() / "avatars_corridor.yaml", scenes_dir() / "avatars_crossing.yaml"


_RUNS: dict = {}


def in_process(scene: Path):
    """The two avatars of `scene`, in process, once per session (what the graph must
    commit too)."""
    if scene not in _RUNS:
        _RUNS[scene] = run_avatars(scene, 5, 0)
    return _RUNS[scene]


@pytest.fixture(scope="module")
def walked_track(skeleton):
    """A real track: the first 4 s of key frames scene C's avatar committed (its arms
    moving out of the way and swinging, its root turning round the posts)."""
    rec = run_pass_test("C", 5, 0, keep_frames=True, max_time_s=4.0)
    frames = {f.time_ns: f for f, kind in rec.history if kind == "commit"}
    keys = [frames[t] for t in sorted(frames)]
    return Track("other", np.array([f.time_ns / 1e9 for f in keys]), np.stack([f.q for f in keys]),
                 np.array([f.distance for f in keys]))


def _surface_points(shape, pose: np.ndarray) -> np.ndarray:
    """Points on a body part's surface at `pose`, in the world (m, 3)."""
    if shape.kind == "box":
        g = np.array(np.meshgrid(*[np.linspace(-h, h, 3) for h in np.asarray(shape.size) / 2])).reshape(3, -1).T
    else:
        half = shape.length / 2 if shape.kind == "capsule" else 0.0
        ang = np.linspace(0, 2 * np.pi, 8, endpoint=False)
        ring = np.stack([np.cos(ang), np.sin(ang), np.zeros_like(ang)], 1) * shape.radius
        g = np.concatenate([ring + [0, 0, z] for z in np.linspace(-half, half, 5)]
                           + [np.array([[0, 0, half + shape.radius], [0, 0, -half - shape.radius]])])
    return g @ pose[:3, :3].T + pose[:3, 3]


@pytest.fixture(scope="module")
def swept_parts(skeleton, walked_track):
    """The walked track swept as the planners take it (1 cm pad), and the parts posed
    exactly (no pad)."""
    return TrackSweeper(skeleton).sweep(walked_track), TrackSweeper(skeleton, 0.0)


@settings(max_examples=60, deadline=None)
@given(at=st.floats(-0.1, 1.1), width=st.sampled_from([0.0, 0.02, 0.1, 0.4, 0.9]), back=st.floats(0.0, 1.0))
def test_a_swept_track_holds_the_avatar_as_drawn_at_every_instant_of_a_window(swept_parts, walked_track, at, width,
                                                                               back):
    """A window's box of each part (what the kernels bound distances to) holds the part as
    drawn at any instant of the window, before the track's first time and after its last
    too: no bound against it can exceed the exact distance."""
    swept, exact = swept_parts
    t0, t1 = walked_track.times_s[0], walked_track.times_s[-1]
    t = t0 - 0.5 + at * (t1 - t0 + 1.0)         # from half a second before to half after
    a = t - back * width
    centre, axes, half, lohi = swept.windows(np.array([[a, a + width]]))
    q, d = walked_track.sample(np.array([t]))
    poses = exact.poses(q, d)[0]
    for p, shape in enumerate(exact.shapes):
        points = _surface_points(shape, poses[p])
        local = (points - centre[0, p]) @ axes[0, p]
        assert np.all(np.abs(local) <= half[0, p] + 1e-9), (shape.name, t, a, width)
        assert np.all(points >= lohi[0, 0] - 1e-9) and np.all(points <= lohi[0, 1] + 1e-9)


def test_a_swept_track_bounds_another_body_no_closer_than_the_exact_distance(skeleton, walked_track):
    """The bounds kernels' clearance of another body (a hand, anywhere near) from a swept
    track over a window is never more than coal's exact distance between that body and
    the track's parts as posed at an instant of the window."""
    import coal
    from scipy.spatial.transform import Rotation

    from ctroad.collision.batched import Body, bounds
    from ctroad.collision.geometry import shape_geometry, transform
    from ctroad.session.world import World

    movers = World.build("C").checker.movers([walked_track])
    exact = TrackSweeper(skeleton, 0.0)
    hand = Body.whole(skeleton, ("l_hand",))
    geom = shape_geometry(skeleton.shapes["l_hand"])
    parts = [shape_geometry(s) for s in exact.shapes]
    rng = np.random.default_rng(4)
    req, res = coal.DistanceRequest(), coal.DistanceResult()
    t0, t1 = walked_track.times_s[0], walked_track.times_s[-1]
    near = 0
    for _ in range(60):
        a, width = rng.uniform(t0, t1), float(rng.choice([0.0, 0.1, 0.4]))
        t = a + rng.uniform(0, 1) * width
        q, d = walked_track.sample(np.array([t]))
        poses = exact.poses(q, d)[0]
        probe = np.eye(4)
        probe[:3, :3] = Rotation.random(random_state=rng).as_matrix()
        probe[:3, 3] = poses[rng.integers(len(poses)), :3, 3] + rng.normal(0, 0.25, 3)
        rows = movers.rows(np.array([[a, a + width]]), probe[:3, 3] - 0.2, probe[:3, 3] + 0.2, 0.5)
        least = float(bounds(hand, probe[None, None], rows.obstacles, exact_below=0.03).least[0]) \
            if len(rows.obstacles) else np.inf
        true = np.inf
        for g, m in zip(parts, poses):
            res.clear()
            true = min(true, coal.distance(geom, transform(probe), g, transform(m), req, res))
        assert least <= true + 1e-9, (least, true)
        near += true < 0.5
    assert near > 30


def test_a_track_past_its_key_frames_stands_and_its_prediction_walks_on(walked_track):
    t = walked_track
    q, _ = t.sample(np.array([t.times_s[-1] + 5.0]))
    assert np.array_equal(q[0], t.q[-1])
    p = t.predicted(2.0)
    assert p.times_s[-1] == pytest.approx(t.times_s[-1] + 2.0)
    step = (t.q[-1, :2] - t.q[-2, :2]) / (t.times_s[-1] - t.times_s[-2])
    assert np.allclose(p.q[-1, :2], t.q[-1, :2] + 2.0 * step)
    assert np.array_equal(p.q[-1, 2:], t.q[-1, 2:])      # everything but where it stands is held
    still = Track.still("x", 1.0, t.q[0], 0.0)
    assert still.predicted() is still


def test_scene_avatars_load_and_bad_ones_name_the_field(tmp_path):
    sc = load_scene(CORRIDOR)
    assert sc.avatar_names == ("a0", "a1")
    a1 = sc.for_avatar("a1")
    assert a1.start[1] == 8 and a1.passed(0.0, 0.5) and not a1.passed(0.0, 1.5)
    with pytest.raises(KeyError, match="a0, a1"):
        sc.for_avatar("a2")
    assert torso_passes(CORRIDOR) is None and torso_passes(CROSSING) is None    # `ctroad scene check`: each course
    base = {"name": "x", "obstacles": [], "avatars": [{"start": {"x": 0, "z": 0}, "finish_distance": 3}]}
    for bad, field, message in (
        ({**base, "start": {"x": 0, "z": 0}}, "start", "no top-level start"),
        ({**base, "avatars": base["avatars"] * 2}, "avatars[1].name", "unique name"),
        ({**base, "avatars": [{"name": "a b", "start": {"x": 0, "z": 0}, "finish_distance": 3}]},
         "avatars[0].name", "letters, digits"),
        ({**base, "avatars": [{"start": {"x": 0, "z": 0}}]}, "avatars[0]", "finish_distance"),
    ):
        if field == "avatars[1].name":
            bad = {**base, "avatars": [{"name": "p", **base["avatars"][0]}, {"name": "p", **base["avatars"][0]}]}
        with pytest.raises(DataFileError, match=message) as err:
            load_scene(write_yaml(tmp_path, "bad.yaml", bad))
        assert "bad.yaml" in str(err.value) and field in str(err.value)


def test_avatars_that_touch_where_they_start_are_refused_and_one_avatar_runs_alone(tmp_path):
    two = {"name": "x", "obstacles": [], "avatars": [
        {"name": "p", "start": {"x": 0, "z": 0}, "finish_distance": 3},
        {"name": "q", "start": {"x": 0.3, "z": 0}, "finish_distance": 3}]}
    with pytest.raises(DataFileError, match="p and q touch"):
        run_avatars(write_yaml(tmp_path, "two.yaml", two), 3, 0)
    with pytest.raises(DataFileError, match="two.yaml: avatars: the scene has 2 avatars"):
        run_pass_test(write_yaml(tmp_path, "two.yaml", two), 3, 0)
    from ctroad.runtime.launch_file import LaunchError, load_launch   # the process graph refuses it too

    with pytest.raises(LaunchError, match="p and q touch"):
        load_launch(Path(__file__).parents[2] / "launch" / "avatars.yaml",
                    {"scene": str(tmp_path / "two.yaml"), "avatars": "p q"})


def test_avatar_contacts_are_exact_distances_between_bodies(skeleton, walked_track):
    meter = AvatarContacts(skeleton)
    q = walked_track.q[0].copy()
    other = q.copy()
    other[0] += 1.0                      # a metre to the side: the hands are 0.6 m apart
    d, _ = meter.distance(q, other)
    assert 0.4 < d < 0.7
    other[0] = q[0] + 0.3                # overlapping shoulders
    assert meter.distance(q, other)[0] < 0


@pytest.mark.parametrize("scene", [CORRIDOR, CROSSING], ids=["corridor-1.4m", "right-angle"])
def test_two_avatars_pass_each_other_without_touching(scene):
    rec = in_process(scene)
    s = rec.summary
    assert s["passed"], s
    assert s["collisions_shown"] == 0 and s["avatar_contacts_shown"] == 0
    assert s["closest_avatars_m"] > 0
    for one in s["per_avatar"].values():
        assert one["collisions_shown"] == 0 and one["avatar_collisions_shown"] == 0
    if scene == CORRIDOR:
        # they pass each other within arm's reach, each off the lane (keeping right)
        assert s["closest_avatars_m"] < 0.3
        assert all(one["detours"] > 0 for one in s["per_avatar"].values())
    else:
        # one of them gave way to the other
        assert sum(one["waits"] for one in s["per_avatar"].values()) > 0


@pytest.mark.parametrize("scene,queue_size", [(CROSSING, 4), (CORRIDOR, 3)], ids=["right-angle-4", "corridor-1.4m-3"])
def test_the_later_avatar_yields_and_no_frame_is_refused(scene, queue_size):
    """At the crossing at |Q| = 4 both avatars committed arm motions past what the other
    had committed, each planned around the other's arms held as they were: a hand met
    the other's hand in the key frames, the guard refused four frames and both backed
    off. With the right of way, a1 waits for a0's key frames there and plans around
    them. In the corridor at |Q| = 3 a1 then waited where a0 had planned around it
    walking on, and a0's forearm came through where it stood (five frames refused):
    the planners plan around another avatar standing where its track ends too."""
    s = run_avatars(scene, queue_size, 0).summary
    assert s["passed"] and s["straight"], s
    assert s["collisions_shown"] == 0 and s["avatar_contacts_shown"] == 0
    a0, a1 = s["per_avatar"]["a0"], s["per_avatar"]["a1"]
    assert a0["right_of_way_yields"] == 0 and a1["right_of_way_yields"] > 0
    assert a0["resets"] == a1["resets"] == 1       # the first frame's, and no back-off


def _avatar_pipeline(name: str, scene: Path, out: Path) -> list:
    """One avatar's nodes as launch/avatars.yaml starts them: in namespace `name`."""
    from ctroad.nodes.global_planner import GlobalPlannerNode
    from ctroad.nodes.input import InputNode
    from ctroad.nodes.local_planner import LocalPlannerNode
    from ctroad.nodes.playback import PlaybackNode
    from ctroad.runtime.testing import NodeHarness

    common = {"scene": str(scene), "avatar": name}
    nodes = [NodeHarness(PlaybackNode, f"{name}/playback", namespace=name,
                         params={**common, "avatars": "a0 a1", "queue_size": 5, "seed": 0, "out": str(out),
                                 "await_cmd": True}),
             NodeHarness(InputNode, f"{name}/input", namespace=name),
             NodeHarness(GlobalPlannerNode, f"{name}/global_planner", params=common, namespace=name)]
    return nodes + [NodeHarness(LocalPlannerNode, f"{name}/planner_{g}", namespace=name,
                                params={**common, "group": g, "seed": 0}) for g in ("waist", "hl", "hr")]


def test_two_avatar_pipelines_on_one_bus_commit_what_the_in_process_run_commits(tmp_path):
    """The process graph's rule with only the sockets taken away (tests/pipeline launches
    launch/avatars.yaml itself): each pipeline in its namespace, the tracks on the shared
    topic, every frame waiting for the tracks it needs. (The right-angle crossing gives
    equal fingerprints too, `ctroad launch launch/avatars.yaml
    scene:=scenes/avatars_crossing.yaml clock:=lockstep`; 27 s more here.)"""
    scene = CORRIDOR
    import json

    from ctroad.messages.avatar import AVATAR_STATE, AVATAR_TRACKS
    from ctroad.runtime.testing import HarnessGraph

    a0, a1 = _avatar_pipeline("a0", scene, tmp_path), _avatar_pipeline("a1", scene, tmp_path)
    assert a0[0].subscribes("/a0/plan/root") and not a0[0].subscribes("/plan/root")
    assert a0[0].subscribes("/avatars/track") and a1[3].subscribes("/a1/plan/root")
    graph = HarnessGraph(*a0, *a1)
    keeper = a0[0]
    for _ in range(30 * 30):
        graph.tick(33_333_333)
        if keeper.stopped:
            break
        assert not keeper.holding and not a1[0].holding, (keeper.holding, a1[0].holding)
    assert keeper.stopped and keeper.stop_reason == "run finished"
    world = json.loads((tmp_path / "summary.json").read_text())
    local = in_process(scene).summary
    for name in ("a0", "a1"):
        mine = json.loads((tmp_path / name / "summary.json").read_text())
        assert mine["avatar"] == name
        assert mine["keyframes_sha256"] == local["per_avatar"][name]["keyframes_sha256"], name
        for key in ("passed", "passed_time_s", "planner_calls_total", "collisions_shown", "avatar_collisions_shown"):
            assert mine[key] == local["per_avatar"][name][key], (name, key)
        assert world["per_avatar"][name]["keyframes_sha256"] == mine["keyframes_sha256"]
    for key in ("passed", "straight", "collisions_shown", "avatar_contacts_shown", "closest_avatars_m"):
        assert world[key] == local[key], key
    assert world["avatars"] == ["a0", "a1"] and world["passed"]
    # each showed its own frames on its own topic; both tracks went on the shared one
    assert len(a0[0].sent(AVATAR_STATE)) and len(a1[0].sent(AVATAR_STATE))
    assert {t.name for t in a0[0].sent(AVATAR_TRACKS)} == {"a0"} and a1[0].sent(AVATAR_TRACKS)[-1].final
    assert all(not h.bad_messages for h in (*a0, *a1))


def test_a_launch_that_leaves_an_avatar_out_or_names_one_not_in_the_scene_starts_nothing():
    from ctroad.runtime.launch_file import LaunchError, load_launch

    launch = Path(__file__).parents[2] / "launch"
    spec = load_launch(launch / "avatars.yaml", {"scene": str(CROSSING)})
    assert sorted({n.namespace for n in spec.nodes}) == ["", "a0", "a1"]
    with pytest.raises(LaunchError, match=r"argument avatars:='a0': expected the avatars of scene .*: a0 a1"):
        load_launch(launch / "avatars.yaml", {"avatars": "a0"})
    with pytest.raises(LaunchError, match=r"argument avatars:='a0 b7': expected the avatars"):
        load_launch(launch / "avatars.yaml", {"avatars": "a0 b7"})
    from ctroad.nodes.global_planner import GlobalPlannerNode
    from ctroad.runtime.node import NodeError
    from ctroad.runtime.testing import NodeHarness

    with pytest.raises(NodeError, match=r"parameter avatar: expected one of the avatars .*: a0, a1, got 'b7'"):
        NodeHarness(GlobalPlannerNode, params={"scene": str(CORRIDOR), "avatar": "b7"})
    with pytest.raises(LaunchError, match=r"has 2 avatars \(a0, a1\): launch/avatars.yaml runs a pipeline for each"):
        load_launch(launch / "scene.yaml", {"scene": str(CORRIDOR)})


def test_the_exchange_hands_a_frame_the_tracks_after_the_frame_before_and_finished_avatars_standing():
    from ctroad.session.avatars import BEFORE_FIRST, TrackExchange

    def track(name, t, x):
        return Track(name, np.array([t, t + 0.5]), np.array([[x, 0.0], [x + 0.5, 0.0]]), np.array([0.0, 0.5]))

    ex = TrackExchange("a0", ["a0", "a1", "a2"], exact=True)
    assert ex.others == ("a1", "a2") and ex.for_frame(BEFORE_FIRST) is None
    assert not ex.add(track("zz", 0.0, 0.0), BEFORE_FIRST, False)        # not of this world
    ex.add(track("a1", 0.0, 1.0), BEFORE_FIRST, False)
    assert ex.for_frame(BEFORE_FIRST) is None                             # a2's is still missing
    ex.add(track("a2", 0.0, 2.0), BEFORE_FIRST, False)
    assert [t.q[0, 0] for t in ex.for_frame(BEFORE_FIRST)] == [1.0, 2.0]
    ex.add(track("a1", 0.0, 1.1), 0, False)
    ex.add(track("a1", 0.033, 1.2), 33, False)                           # one frame ahead: kept for later
    assert ex.for_frame(0) is None
    ex.add(track("a2", 0.0, 2.1), 0, True)                               # a2 finished at frame 0
    assert [t.q[0, 0] for t in ex.for_frame(0)] == [1.1, 2.1]
    later = ex.for_frame(33)
    assert later[0].q[0, 0] == 1.2 and len(later[1].times_s) == 1 and later[1].q[0, 0] == 2.1   # standing
    assert ex.standing.keys() == {"a2"} and not ex.all_standing and ex.last_after_ns == 0
    wall = TrackExchange("a0", ["a0", "a1"], exact=False)
    assert wall.for_frame(BEFORE_FIRST) == ()                             # nothing heard: nobody to avoid
    wall.add(track("a1", 0.0, 1.0), 5, False)
    wall.add(track("a1", 0.0, 1.5), 40, False)
    assert wall.for_frame(1000)[0].q[0, 0] == 1.5                        # the latest, whatever frame
