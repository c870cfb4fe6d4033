"""Launch files: each kind of bad file gives its own clear error, and starts nothing."""
from __future__ import annotations

import re
import textwrap

import pytest

from ctroad.runtime.launch_file import LaunchError, format_arguments, launch_arguments, load_launch, parse_overrides
from ctroad.runtime.parameters import declared_parameters
from .support import LAUNCH_DIR, ctroad

SINK = "  - name: sink\n    module: ctroad.nodes.demo_sink\n"


def write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def test_demo_files_are_valid_and_args_substitute_with_types():
    spec = load_launch(LAUNCH_DIR / "demo_graph.yaml", parse_overrides(["rate_hz:=250", "out:=/tmp/x y"]))
    src = next(n for n in spec.nodes if n.name == "source")
    assert src.params["rate_hz"] == 250 and src.params["hold_for_ack"] is False
    assert next(n for n in spec.nodes if n.name == "sink").params["out"] == "/tmp/x y"
    relay = next(n for n in spec.nodes if n.name == "relay")
    assert relay.respawn.enabled and relay.respawn.max == 3 and relay.respawn.delay_s == 0.2
    ls = load_launch(LAUNCH_DIR / "demo_lockstep.yaml", {"out": "/tmp/o"})
    assert ls.clock_mode == "lockstep" and ls.ticks == 400 and len(ls.nodes) == 3
    assert next(n for n in ls.nodes if n.name == "source").params["gain"] == 3.0


def test_inline_substitution_and_include_args(tmp_path):
    write(tmp_path, "child.yaml", """\
        args: {who: {doc: required}}
        nodes:
          - name: sink
            module: ctroad.nodes.demo_sink
            params: {out: "/tmp/$(arg who).txt"}
            env: {LEVEL: 3}
    """)
    top = write(tmp_path, "top.yaml", """\
        args: {name: bob}
        include:
          - {file: child.yaml, args: {who: $(arg name)}}
    """)
    spec = load_launch(top, {"name": "ann"})
    assert spec.nodes[0].params["out"] == "/tmp/ann.txt" and spec.nodes[0].env == {"LEVEL": "3"}


BAD = {
    "unknown_key": ("nodes:\n  - name: sink\n    module: ctroad.nodes.demo_sink\n    respwn: true\n",
                    r"bad\.yaml:4:5: nodes\[0\]: unknown key 'respwn' \(expected one of: name, module"),
    "unknown_top_key": ("node:\n" + SINK, r"bad\.yaml:1:1: top level: unknown key 'node'"),
    "wrong_type": ("nodes:\n  - name: sink\n    module: ctroad.nodes.demo_sink\n    respawn: {delay_s: soon}\n",
                   r"bad\.yaml:4:24: nodes\[0\]\.respawn\.delay_s: expected seconds >= 0, got 'soon'"),
    "wrong_type_bool": ("nodes:\n  - name: sink\n    module: ctroad.nodes.demo_sink\n    required: 1\n",
                        r"bad\.yaml:4:15: nodes\[0\]\.required: expected true or false, got 1"),
    "missing_module": ("nodes:\n  - name: sink\n    module: ctroad.nodes.no_such_node\n",
                       r"bad\.yaml:3:13: nodes\[0\]\.module: module 'ctroad\.nodes\.no_such_node' not found"),
    "missing_package": ("nodes:\n  - name: sink\n    module: nopkg_xyz.node\n",
                        r"bad\.yaml:3:13: nodes\[0\]\.module: module 'nopkg_xyz\.node' cannot be found"),
    "missing_function": ("nodes:\n  - name: sink\n    entry_point: ctroad.nodes.demo_sink:nothing\n",
                         r"bad\.yaml:3:18: nodes\[0\]\.entry_point: module 'ctroad\.nodes\.demo_sink' defines no function 'nothing'"),
    "both_module_and_entry": ("nodes:\n  - name: sink\n    module: a\n    entry_point: a:b\n",
                              r"bad\.yaml:2:5: nodes\[0\]: node sink: give exactly one of 'module' or 'entry_point'"),
    "reserved_name": ("nodes:\n  - name: bus\n    module: ctroad.nodes.demo_sink\n",
                      r"bad\.yaml:2:11: nodes\[0\]\.name: 'bus' is reserved"),
    "param_not_plain": ("nodes:\n" + SINK + "    params: {when: 2024-01-02}\n",
                        r"bad\.yaml:4:13: nodes\[0\]\.params: expected plain values .*date"),
    "missing_name": ("nodes:\n  - module: ctroad.nodes.demo_sink\n", r"bad\.yaml:2:5: nodes\[0\]: missing key 'name'"),
    "duplicate_node": ("nodes:\n" + SINK + SINK, r"bad\.yaml:4: node name 'sink' is already used at .*bad\.yaml:2"),
    "bad_remap": ("nodes:\n" + SINK + "    remap: {/demo/relayed: not-a-topic}\n",
                  r"bad\.yaml:4:12: nodes\[0\]\.remap: bad topic name 'not-a-topic'"),
    "unknown_arg_use": ("nodes:\n" + SINK + "    params: {out: $(arg nowhere)}\n",
                        r"bad\.yaml:4:19: nodes\[0\]\.params\.out: \$\(arg nowhere\): no such argument \(declared: none\)"),
    "required_arg": ("args: {out: {doc: x}}\nnodes:\n" + SINK, r"bad\.yaml: argument 'out' is required \(give out:=VALUE\)"),
    "bad_clock": ("clock: {mode: lockstep, tick_ns: 0}\nnodes:\n" + SINK,
                  r"bad\.yaml:1:34: clock\.tick_ns: expected an integer > 0 \(ns\), got 0"),
    "bad_transport": ("bus: {transport: udp}\nnodes:\n" + SINK, r"bad\.yaml:1:18: bus\.transport: expected ipc or tcp, got 'udp'"),
    "not_yaml": ("nodes: [\n", r"bad\.yaml:2:1: not valid YAML"),
    "empty": ("", r"bad\.yaml: empty launch file"),
    "no_nodes": ("args: {a: 1}\n", r"bad\.yaml: no nodes to launch"),
    "missing_include": ("include: [nothere.yaml]\n", r"bad\.yaml:1:11: include: cannot read launch file .*nothere\.yaml"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_each_bad_file_has_its_own_error(tmp_path, case):
    text, pattern = BAD[case]
    with pytest.raises(LaunchError, match=pattern):
        load_launch(write(tmp_path, "bad.yaml", text))


def test_include_cycle_names_the_chain(tmp_path):
    write(tmp_path, "a.yaml", "include: [b.yaml]\nnodes:\n" + SINK)
    write(tmp_path, "b.yaml", "include: [a.yaml]\n")
    with pytest.raises(LaunchError, match=r"b\.yaml:1:11: include\[0\]: include cycle: a\.yaml → b\.yaml → a\.yaml"):
        load_launch(tmp_path / "a.yaml")


def test_included_file_may_not_set_the_bus(tmp_path):
    write(tmp_path, "child.yaml", "bus: {transport: tcp}\nnodes:\n" + SINK)
    write(tmp_path, "top.yaml", "include: [child.yaml]\n")
    with pytest.raises(LaunchError, match=r"child\.yaml:1:6: bus: allowed only in the top-level"):
        load_launch(tmp_path / "top.yaml")


def test_overrides():
    assert parse_overrides(["a:=1", "b:=x", "c:=true", "d:=", "e:=[1"]) == \
        {"a": 1, "b": "x", "c": True, "d": "", "e": "[1"}
    with pytest.raises(LaunchError, match="expected name:=value"):
        parse_overrides(["a=1"])
    with pytest.raises(LaunchError, match=r"unknown argument 'nope' \(declared: rate_hz, count"):
        load_launch(LAUNCH_DIR / "demo_graph.yaml", {"nope": 1})


def test_cli_exits_2_and_starts_nothing(tmp_path, runtime_env):
    marker = tmp_path / "sink_started.txt"
    bad = write(tmp_path, "bad.yaml", f"""\
        nodes:
          - name: sink
            module: ctroad.nodes.demo_sink
            params: {{out: {marker}}}
          - name: broken
            module: ctroad.nodes.demo_relay
            respawn: {{max: many}}
    """)
    r = ctroad("launch", str(bad), env=runtime_env)
    assert r.returncode == 2
    assert "ctroad launch: error:" in r.stderr and "nodes[1].respawn.max: expected an integer >= 0, got 'many'" in r.stderr
    assert "[launch] started" not in r.stdout
    assert not marker.exists()
    ok = ctroad("launch", "--check", str(LAUNCH_DIR / "demo_graph.yaml"), env=runtime_env)
    assert ok.returncode == 0 and "valid, 3 nodes" in ok.stdout


@pytest.mark.parametrize("argv", [["launch"], ["topic"], ["topic", "echo"], ["topic", "hz"],
                                  ["topic", "list"], ["node"], ["node", "list"]])
def test_help_everywhere(argv, runtime_env):
    r = ctroad(*argv, "--help", env=runtime_env)
    assert r.returncode == 0 and "usage: ctroad" in r.stdout


def test_introspection_without_a_graph_is_a_clear_error(runtime_env):
    r = ctroad("node", "list", env=runtime_env)
    assert r.returncode == 2 and "no running graph found" in r.stderr


# -- arguments that reach node parameters: checked before anything starts ----------------------

BAD_ARGUMENTS = [
    ("queue_size:=0", r"argument queue_size:=0: expected an integer >= 1"),
    ("queue_size:=x", r"argument queue_size:='x': expected an integer >= 1"),
    ("seed:=-1", r"argument seed:=-1: expected an integer >= 0"),
    ("planner:=nope", r"argument planner:='nope': unknown planner 'nope'; known planners: .*ctroadmap"),
    ("clock:=sometimes", r"clock\.mode: argument clock:='sometimes': expected wall or lockstep"),
    ("params:=walk_speed=nan", r"argument params:='walk_speed=nan': parameter walk_speed: expected a finite number"),
    ("scene:=Z", r"argument 'scene' cannot be given here: include\[0\] sets scene: 'C'"),
    ("skeleton:=nope", r"argument skeleton:='nope': parameter skeleton: expected 'bundled', an avatar in "
                       r"scenes/avatars or a skeleton or bone-map file, got 'nope'"),
]


# `launch --check` and `launch` validate by the same code before anything starts: every
# argument is checked with --check, and two of them (a node parameter, a planner) also
# by a launch that must then start nothing.
@pytest.mark.parametrize("arg,expected,check", [(a, e, True) for a, e in BAD_ARGUMENTS]
                         + [(a, e, False) for a, e in BAD_ARGUMENTS if a in ("queue_size:=0", "planner:=nope")])
def test_a_bad_argument_exits_2_naming_it_and_starts_nothing(arg, expected, check, runtime_env):
    r = ctroad("launch", *(["--check"] if check else []), str(LAUNCH_DIR / "scene_c.yaml"), arg, env=runtime_env)
    assert r.returncode == 2, r.stdout + r.stderr
    assert re.search(expected, r.stderr), r.stderr
    assert "[launch] started" not in r.stdout


def test_the_scene_files_are_the_scene_launch_with_the_scene_chosen():
    c = load_launch(LAUNCH_DIR / "scene_c.yaml", {"queue_size": 4, "record": False})
    direct = load_launch(LAUNCH_DIR / "scene.yaml", {"scene": "C", "queue_size": 4, "record": False})
    assert [(n.name, n.params) for n in c.nodes] == [(n.name, n.params) for n in direct.nodes]
    assert c.args["scene"] == "C" and c.args["queue_size"] == 4
    assert "recorder" not in [n.name for n in c.nodes] and c.clock_mode == "wall" and c.sigint_timeout_s == 180
    interactive = load_launch(LAUNCH_DIR / "interactive.yaml", {"port": 0, "queue_size": 3})
    names = [n.name for n in interactive.nodes]
    assert "viewer" in names and "input" not in names and "recorder" not in names
    pb = next(n for n in interactive.nodes if n.name == "playback")
    assert pb.params["endless"] is True and pb.params["queue_size"] == 3
    assert interactive.sigint_timeout_s == 15          # the including file's own setting wins


def test_conditions_and_forwarding_includes(tmp_path):
    write(tmp_path, "child.yaml", """\
        args: {rate_hz: 100, with_relay: true}
        clock: {mode: lockstep, tick_ns: 5}
        nodes:
          - name: sink
            module: ctroad.nodes.demo_sink
          - name: relay
            if: $(arg with_relay)
            module: ctroad.nodes.demo_relay
          - name: source
            module: ctroad.nodes.demo_source
            params: {rate_hz: $(arg rate_hz)}
    """)
    top = write(tmp_path, "top.yaml", "include: [{file: child.yaml, forward: true}]\n")
    spec = load_launch(top, {"rate_hz": 7, "with_relay": False})
    assert [n.name for n in spec.nodes] == ["sink", "source"] and spec.skipped == ["relay (if: with_relay is false)"]
    assert spec.nodes[1].params["rate_hz"] == 7 and spec.clock_mode == "lockstep"
    assert spec.args == {"rate_hz": 7, "with_relay": False}
    with pytest.raises(LaunchError, match=r"unknown argument 'rate' \(declared: none; taken by its includes: rate_hz"):
        load_launch(top, {"rate": 7})
    bad = write(tmp_path, "bad.yaml", "nodes:\n" + SINK + "    unless: maybe\n")
    with pytest.raises(LaunchError, match=r"nodes\[0\]\.unless: expected true, false or a comparison .*, got 'maybe'"):
        load_launch(bad)


def test_an_argument_with_choices_and_conditions_that_compare_it(tmp_path):
    top = write(tmp_path, "top.yaml", """\
        args:
          viewer: {default: false, choices: [false, true, foxglove]}
        nodes:
          - name: sink
            unless: $(arg viewer) == true
            module: ctroad.nodes.demo_sink
          - name: relay
            if: $(arg viewer) == foxglove
            module: ctroad.nodes.demo_relay
          - name: source
            if: $(arg viewer) != false
            module: ctroad.nodes.demo_source
    """)
    assert [n.name for n in load_launch(top).nodes] == ["sink"]
    assert [n.name for n in load_launch(top, {"viewer": "foxglove"}).nodes] == ["sink", "relay", "source"]
    spec = load_launch(top, parse_overrides(["viewer:=true"]))
    assert [n.name for n in spec.nodes] == ["source"]
    assert "sink (unless: $(arg viewer) == true is true)" in spec.skipped
    with pytest.raises(LaunchError, match=r"argument viewer:='foxglov': expected one of false, true, foxglove"):
        load_launch(top, {"viewer": "foxglov"})
    assert "viewer :=false  (one of false, true, foxglove)" in format_arguments(launch_arguments(top))
    bad = write(tmp_path, "bad.yaml", "args:\n  mode: {default: a, choices: a}\n" + "nodes:\n" + SINK)
    with pytest.raises(LaunchError, match=r"args\.mode\.choices: expected a list of values"):
        load_launch(bad)


def test_a_node_parameter_is_checked_against_its_declaration(tmp_path):
    value = write(tmp_path, "value.yaml", """\
        nodes:
          - name: playback
            module: ctroad.nodes.playback
            params: {scene: A, queue_size: 0}
    """)
    with pytest.raises(LaunchError, match=r"value\.yaml:4:36: node playback: parameter queue_size: expected an "
                                          r"integer >= 1 and <= 1000, got 0"):
        load_launch(value)
    typo = write(tmp_path, "typo.yaml", "nodes:\n  - name: renderer\n    module: ctroad.nodes.renderer\n"
                                        "    params: {widht: 3}\n")
    with pytest.raises(LaunchError, match=r"node renderer: unknown parameter 'widht' \(declared: width, height"):
        load_launch(typo)


def test_the_pipeline_arguments_take_the_defaults_the_nodes_declare(tmp_path):
    """scene.yaml declares no default a node declares too: the launch, the node run on its
    own and `ctroad run` cannot disagree."""
    args = launch_arguments(LAUNCH_DIR / "scene_c.yaml")
    assert "scene" not in args                     # scene_c.yaml's include sets it
    for name, module, param in (("queue_size", "playback", "queue_size"), ("await_cmd", "playback", "await_cmd"),
                                ("input", "input", "mode"), ("width", "renderer", "width"), ("port", "viewer", "port")):
        declared = declared_parameters(f"ctroad.nodes.{module}")[param]
        assert args[name].default == declared.default and args[name].default_from == f"ctroad.nodes.{module}:{param}"
    assert args["await_cmd"].default is True       # lockstep waits for the input node's answer to each frame
    assert load_launch(LAUNCH_DIR / "scene_c.yaml", check_parameters=False).args["queue_size"] == \
        declared_parameters("ctroad.nodes.playback")["queue_size"].default
    listed = ctroad("launch", str(LAUNCH_DIR / "scene_c.yaml"), "--show-args")
    assert listed.returncode == 0 and re.search(r"queue_size +:=5 +\[default of ctroad.nodes.playback:queue_size\]",
                                                listed.stdout), listed.stdout
    for body, expected in (("{default_from: ctroad.nodes.playback:queue}", r"declares no parameter 'queue'"),
                           ("{default_from: ctroad.nodes.playback:scene}", r"'scene' of ctroad.nodes.playback has no"),
                           ("{default_from: ctroad.nodes.nope}", r"module 'ctroad.nodes.nope' cannot be imported"),
                           ("{default: 3, default_from: ctroad.nodes.playback}", r"not both")):
        bad = write(tmp_path, "bad.yaml", f"args:\n  queue_size: {body}\nnodes:\n" + SINK)
        with pytest.raises(LaunchError, match=r"bad\.yaml:2:\d+: args\.queue_size.*" + expected):
            load_launch(bad)


def test_an_include_in_namespaces_makes_one_copy_per_name(tmp_path):
    write(tmp_path, "one.yaml", """\
        args: {gain: 1.0}
        nodes:
          - name: sink
            module: ctroad.nodes.demo_sink
            params: {out: "/tmp/$(ns).txt"}
            remap: {/demo/relayed: /demo/raw}
        """)
    write(tmp_path, "top.yaml", """\
        args: {who: "a0 a1"}
        include:
          - {file: one.yaml, ns: $(arg who), args: {gain: 2.0}}
          - {file: one.yaml, ns: [solo]}
          - {file: one.yaml}
        """)
    spec = load_launch(tmp_path / "top.yaml")
    assert [(n.name, n.namespace, n.params["out"]) for n in spec.nodes] == [
        ("a0/sink", "a0", "/tmp/a0.txt"), ("a1/sink", "a1", "/tmp/a1.txt"), ("solo/sink", "solo", "/tmp/solo.txt"),
        ("sink", "", "/tmp/.txt")]
    assert load_launch(tmp_path / "top.yaml", {"who": "b"}).nodes[0].name == "b/sink"
    # nested: the namespaces join
    write(tmp_path, "outer.yaml", "include:\n  - {file: top.yaml, ns: world}\n")
    assert load_launch(tmp_path / "outer.yaml").nodes[0].namespace == "world/a0"
    for ns, expected in (('"a b a"', "named twice"), ('"a-b"', "names of letters"), ('""', "one or more names")):
        write(tmp_path, "bad.yaml", f"include:\n  - {{file: one.yaml, ns: {ns}}}\n")
        with pytest.raises(LaunchError, match=rf"bad\.yaml:2:\d+: include\[0\]\.ns: .*{expected}"):
            load_launch(tmp_path / "bad.yaml")


def test_a_namespaced_node_uses_its_topics_under_its_namespace_and_shared_ones_as_they_are():
    from ctroad.messages.avatar import AVATAR_STATE, AVATAR_TRACKS
    from ctroad.messages.demo import DEMO_DATA, DEMO_RELAYED
    from ctroad.messages.runtime import CLOCK, LOG
    from ctroad.messages.topics import TopicError, lookup
    from ctroad.nodes.demo_relay import DemoRelay
    from ctroad.runtime.testing import NodeHarness

    h = NodeHarness(DemoRelay, "a0/relay", namespace="a0", remap={"/demo/relayed": "/demo/other"})
    node = h.node
    assert node.namespace == "a0"
    assert node.wire_name(DEMO_DATA) == "/a0/demo/data" and h.subscribes("/a0/demo/data")
    assert node.wire_name(DEMO_RELAYED) == "/a0/demo/other"     # remapped, then namespaced
    assert [node.wire_name(t) for t in (CLOCK, LOG, AVATAR_TRACKS)] == ["/rt/clock", "/rt/log", "/avatars/track"]
    # tools find a namespaced name's type (the recorder, `ctroad topic echo`)
    assert lookup("/a0/avatar/state") is AVATAR_STATE and lookup("/x/y/avatar/state") is AVATAR_STATE
    with pytest.raises(TopicError):
        lookup("/a0/rt/clock")     # graph-wide topics are never namespaced
