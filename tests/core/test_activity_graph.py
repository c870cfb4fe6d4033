"""Activity graphs exactly as the paper's section 4.1, plus Enhance and its bound."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from hypothesis.extra.numpy import arrays

from ctroad.datafile import DataFileError
from ctroad.motion import ActivityGraph, load_clip, load_clips

from .conftest import write_yaml


@settings(max_examples=60, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(2, 40), st.integers(1, 4)),
              elements=st.floats(-2, 2, allow_nan=False)), st.floats(0.05, 1.5))
def test_edges_are_exactly_the_pairs_closer_than_r(configs, r):
    g = ActivityGraph(configs, r)
    idx, verts = g.vertices()
    for a, i in enumerate(idx):
        expected = {int(idx[b]) for b in range(len(idx)) if b != a and np.linalg.norm(verts[a] - verts[b]) < r}
        assert set(g.neighbors(int(i))) == expected


def test_clips_are_interpolated_into_k_configurations_and_merged():
    clips = load_clips(["arm_swing", "raise_arm_forward"])
    g = ActivityGraph.from_clips(list(clips.values()), k=10, r=0.5)
    pooled = np.concatenate([c.interpolate(10) for c in clips.values()])
    # identical configurations (the swing passes each one twice a period; the raise
    # starts where the swing is at phase 0) become one vertex
    assert g.size == len(np.unique(pooled.round(9), axis=0)) < 20
    _, verts = g.vertices()
    for q in pooled:
        assert np.min(np.linalg.norm(verts - q, axis=1)) < 1e-9
    swing = clips["arm_swing"].interpolate(10)
    np.testing.assert_allclose(swing[0], clips["arm_swing"].sample(0.0)[0])
    np.testing.assert_allclose(clips["arm_swing"].sample(1.25), clips["arm_swing"].sample(0.25))  # periodic


def test_enhance_links_new_vertices_and_forgets_the_oldest_past_the_cap():
    g = ActivityGraph(np.array([[0.0], [1.0]]), r=0.6, max_added=3)
    a = g.add(np.array([0.5]))
    assert set(g.neighbors(a)) == {0, 1} and a in g.neighbors(0)
    for x in (2.0, 3.0, 4.0):
        g.add(np.array([x]))
    g.settle()
    assert g.size == 2 + 3  # clip vertices are never forgotten; the oldest addition was
    assert a not in g.neighbors(0)


def test_bad_clip_file(tmp_path):
    path = write_yaml(tmp_path, "c.yaml", {"name": "c", "group": "arm", "keys": [[0.0, 1, 2, 3], [1.0, 1, 2, 3, 4]]})
    with pytest.raises(DataFileError, match=r"keys\[0\]: expected a list of 5 numbers"):
        load_clip(path)
    path = write_yaml(tmp_path, "c.yaml", {"name": "c", "group": "leg", "keys": [[0.0, 1], [1.0, 1]]})
    with pytest.raises(DataFileError, match="group: expected one of waist, arm"):
        load_clip(path)
    path = write_yaml(tmp_path, "c.yaml", {"name": "c", "group": "waist", "periodic": True,
                                           "keys": [[0.0, 0, 0], [1.0, 1, 0]]})
    with pytest.raises(DataFileError, match="periodic clip's last key to equal its first"):
        load_clip(path)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31), st.integers(1, 60))
def test_the_nearest_vertex_is_found_by_value_as_by_distance_while_vertices_come_and_go(seed, steps):
    """nearest() finds a query equal to a live vertex by its value (a call's start is
    most often the last answer's key frame): the same vertex and distance as the
    distance to every vertex finds, the first of equal ones, -0.0 as 0.0, and never a
    vertex Enhance forgot."""
    rng = np.random.default_rng(seed)
    base = np.round(rng.uniform(-1, 1, (12, 3)), 1)
    base[0] = 0.0
    g = ActivityGraph(base, 0.6, max_added=5)
    for _ in range(steps):
        if rng.random() < 0.5:
            # a vertex's value again (duplicates among added ones), or a new one
            q = g.vertex(int(rng.integers(len(g._v)))).copy() if rng.random() < 0.4 else rng.uniform(-1, 1, 3)
            g.add(q)
            g.settle()
        idx, verts = g.vertices()
        live = idx.tolist()
        for q in [verts[rng.integers(len(verts))], -np.zeros(3), rng.uniform(-1, 1, 3),
                  g._v[int(rng.integers(len(g._v)))]]:
            i, dist = g.nearest(q)
            d = np.linalg.norm(verts - q, axis=1)
            assert i in live and i == int(idx[np.argmin(d)]) and dist == float(d.min())
