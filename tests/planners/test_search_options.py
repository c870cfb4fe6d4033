"""The search's options: declared once (SearchOptions), read by the planner, its specs,
`ctroad run --search` and docs/search.md."""
from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import pytest

from ctroad.cli import build_parser
from ctroad.planning import registry
from ctroad.planning.ctroadmap import SearchOptions, SearchOptionsError
from ctroad.session.parameters import PLANNER, QUEUE_SIZE, SEED

DOC = Path(__file__).resolve().parents[2] / "docs" / "search.md"


def _text(value) -> str:
    return str(value).lower() if isinstance(value, bool) else str(value)


def test_the_docs_table_lists_every_option_with_both_variants_values():
    rows = {m.group(1): (m.group(2), m.group(3))
            for m in re.finditer(r"^\| `(\w+)` \| ([^|]+?) \| ([^|]+?) \|", DOC.read_text(), re.M)}
    improved, paper = SearchOptions(), SearchOptions.paper()
    assert set(rows) == {f.name for f in dataclasses.fields(SearchOptions)}
    for name, (ours, papers) in rows.items():
        assert (ours, papers) == (_text(getattr(improved, name)), _text(getattr(paper, name))), name


def test_the_planner_and_its_specs_read_the_options():
    planner = registry.create("ctroadmap", lookahead_frames="3", reuse="false")
    assert planner.options == dataclasses.replace(SearchOptions(), lookahead_frames=3, reuse=False)
    assert planner.specs.lookahead_frames == 3 and planner.specs.exact_motions
    paper = registry.create("ctroadmap-paper", visited=True)
    assert paper.options == dataclasses.replace(SearchOptions.paper(), visited=True)
    assert not paper.specs.anytime and paper.specs.lookahead_frames == 0
    with pytest.raises(SearchOptionsError, match=r"unknown search option 'lookahed'; known: adaptive_lookahead"):
        registry.create("ctroadmap", lookahed=3)
    with pytest.raises(SearchOptionsError, match=r"search option waist_lead: expected an integer >= 1 .*got 0"):
        registry.create("ctroadmap", waist_lead=0)
    with pytest.raises(registry.PlannerOptionsError, match=r"planner 'canned'"):
        registry.create("canned", reuse=False)


def test_ctroad_runs_options_default_to_what_the_nodes_declare():
    args = build_parser().parse_args(["run", "A"])
    assert (args.queue_size, args.seed, args.planner) == (QUEUE_SIZE.default, SEED.default, PLANNER.default)
    assert build_parser().parse_args(["run", "A", "--search", "reuse=false", "--search", "anytime=no"]).search == \
        ["reuse=false", "anytime=no"]
