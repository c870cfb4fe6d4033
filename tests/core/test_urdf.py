"""Humanoids imported from URDF through a bone map: DeepMimic's humanoid (the URDF in
the pybullet package) as the avatar, and the bad files a user brings."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from ctroad.avatar.kinematics import Kinematics
from ctroad.avatar.bone_map import load_bone_map
from ctroad.avatar.urdf import load_urdf
from ctroad.datafile import DataFileError
from ctroad.params import Params, ParamsError
from ctroad.session.world import World, avatar_path, avatar_skeleton
from ctroad.sim.runner import run_pass_test

pybullet_data = pytest.importorskip("pybullet_data")
URDF = Path(pybullet_data.getDataPath()) / "humanoid" / "humanoid.urdf"
BONE_MAP = avatar_path("deepmimic_humanoid")
HUMANOID = Params(skeleton="deepmimic_humanoid")


@pytest.fixture(scope="module")
def humanoid():
    return load_bone_map(BONE_MAP)


def _urdf_rest_positions(scale=0.25):
    """Each link's origin at rest, straight from the URDF's joint origins (all its rpy
    are 0), in the file's axes: what the importer must reproduce, turned."""
    urdf = load_urdf(URDF)
    at = {"root": np.zeros(3)}
    pending = list(urdf.joints.values())
    while pending:
        for j in list(pending):
            if j.parent in at:
                at[j.child] = at[j.parent] + j.origin[:3, 3] * scale
                pending.remove(j)
            elif j.parent == "base" or j.child == "root":
                pending.remove(j)
    return at


def test_the_humanoid_keeps_the_files_joints_offsets_and_shapes_in_ctroads_axes(humanoid):
    kin = Kinematics(humanoid)
    q = np.zeros((1, len(humanoid.dof_names)))
    world = kin.world(q)
    root = world["humanoid_root"][0, :3, 3]
    files = _urdf_rest_positions()
    # the file faces +x with its right side towards +z; ctroad faces +z with its left at +x
    to_ctroad = lambda p: np.array([-p[2], p[1], p[0]])   # noqa: E731
    for ctroad_joint, link in (("l_shoulder", "left_shoulder"), ("r_elbow", "right_elbow"),
                               ("l_knee", "left_knee"), ("skullbase", "neck"), ("r_wrist", "right_wrist")):
        np.testing.assert_allclose(world[ctroad_joint][0, :3, 3] - root, to_ctroad(files[link]), atol=1e-9)
    assert world["l_shoulder"][0, 0, 3] > 0 > world["r_shoulder"][0, 0, 3], "the left shoulder is at +x"
    # the file's capsules: upper arm 0.72 x 0.25 long, radius 0.18 x 0.25, hanging down
    arm = humanoid.shapes["l_upper_arm"]
    assert arm.kind == "capsule" and arm.length == pytest.approx(0.18) and arm.radius == pytest.approx(0.045)
    axis = (world["l_shoulder"][0] @ arm.local)[:3, 2]
    assert abs(axis[1]) == pytest.approx(1.0)
    assert humanoid.shapes["head"].kind == "sphere" and humanoid.shapes["pelvis"].joint == "humanoid_root"
    # the legs are drawn with the file's shapes, never planned against
    assert {s.name for s in humanoid.leg_shapes} == {"l_thigh", "l_shin", "l_foot", "r_thigh", "r_shin", "r_foot"}
    assert not set(humanoid.shapes) & {s.name for s in humanoid.leg_shapes}


def test_standing_height_puts_the_feet_on_the_floor(humanoid):
    kin = Kinematics(humanoid)
    q = np.zeros((1, len(humanoid.dof_names)))
    world = kin.world(q)
    foot = humanoid.leg_shapes[[s.name for s in humanoid.leg_shapes].index("l_foot")]
    m = world[foot.joint][0] @ foot.local
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * foot.size / 2
    assert (corners @ m[:3, :3].T + m[:3, 3])[:, 1].min() == pytest.approx(0.0, abs=1e-9)


def test_revolute_axes_and_limits_come_from_the_file_and_mean_what_ctroads_do(humanoid):
    kin = Kinematics(humanoid)
    dof = humanoid.dof_index
    q = np.zeros((2, len(humanoid.dof_names)))
    q[1, dof["l_elbow_flex"]] = 1.2
    q[1, dof["l_knee_flex"]] = 1.0
    world = kin.world(q)
    hand = world["l_wrist"][:, :3, 3]
    foot = world["l_ankle"][:, :3, 3]
    assert hand[1, 2] > hand[0, 2] + 0.15, "elbow flex > 0 brings the forearm forward and up"
    assert foot[1, 2] < foot[0, 2] - 0.15, "knee flex > 0 takes the shin backwards"
    assert humanoid.dofs["l_elbow_flex"].upper == 2.4       # the map's limit over the file's pi


def test_neighbours_that_touch_at_rest_are_excluded_and_the_others_checked(humanoid):
    assert frozenset({"l_upper_arm", "l_forearm"}) in humanoid.self_exclude
    assert frozenset({"l_upper_arm", "shoulders"}) in humanoid.self_exclude
    assert frozenset({"l_upper_arm", "torso"}) not in humanoid.self_exclude   # 4 cm apart: an arm may hit it


def test_the_humanoid_walks_scene_c_with_nothing_shown_in_collision():
    summary = run_pass_test("C", 5, 0, params=HUMANOID).summary
    assert summary["passed"] and summary["collisions_shown"] == 0


def test_the_captured_walk_retargets_onto_the_humanoid_as_onto_ctroads_avatar():
    """The bone map gives the file's joints ctroad's names and DOF axes, and both
    skeletons hang their limbs down at rest: DeepMimic's captured walk (captured on
    this very humanoid) becomes the same DOF values on either. (A run with it through
    the node graph: tests/session/test_nodes.py.)"""
    from ctroad.motion.goal import goal_functions

    humanoid = World.build("A", Params(skeleton="deepmimic_humanoid", clip_library="deepmimic"))
    ours = World.build("A", Params(clip_library="deepmimic"))
    assert humanoid.skeleton.name == "deepmimic-humanoid" and humanoid.library.legs is not None
    t = np.linspace(0.0, 3.0, 31)
    for group, goal in goal_functions(humanoid.skeleton, humanoid.library).items():
        other = goal_functions(ours.skeleton, ours.library)[group]
        np.testing.assert_allclose(goal.sample(t, t), other.sample(t, t), atol=1e-9, err_msg=group)
    np.testing.assert_allclose(humanoid.library.legs.values, ours.library.legs.values, atol=1e-9)


# -- bad files ----------------------------------------------------------------------------------

def _map(tmp_path, text: str) -> Path:
    source = BONE_MAP.read_text().replace('"pybullet_data:humanoid/humanoid.urdf"', f'"{URDF}"')
    for old, new in (line.split(" => ") for line in text.strip().splitlines()):
        assert old in source, old
        source = source.replace(old, new)
    path = tmp_path / "map.yaml"
    path.write_text(source)
    return path


def test_a_map_naming_a_joint_the_urdf_lacks_names_both_files(tmp_path):
    path = _map(tmp_path, "{joint: left_elbow, => {joint: left_forearm_hinge,")
    with pytest.raises(DataFileError, match=re.escape(str(path)) + r":\d+: joints\.l_elbow\.joint: .*humanoid\.urdf "
                                            r"has no joint 'left_forearm_hinge' \(its joints: .*left_elbow"):
        load_bone_map(path)


def test_a_urdf_without_the_mapped_joints(tmp_path):
    urdf = tmp_path / "arm.urdf"
    urdf.write_text('<robot name="arm"><link name="root"/><link name="upper"/>'
                    '<joint name="shoulder" type="spherical"><parent link="root"/><child link="upper"/></joint></robot>')
    path = _map(tmp_path, f'"{URDF}" => "{urdf}"')
    with pytest.raises(DataFileError, match=r"joints\.vl5\.joint: .*arm\.urdf has no joint 'chest' \(its joints: shoulder\)"):
        load_bone_map(path)


def test_a_map_that_leaves_a_group_empty(tmp_path):
    path = _map(tmp_path, """
dofs: [l_shoulder_flex, l_shoulder_abduct, l_shoulder_twist], shapes => shapes
{joint: left_elbow, dofs: [l_elbow_flex], => {joint: left_elbow,
""")
    with pytest.raises(DataFileError, match=r"groups\.hl: group 'hl' moves no joint"):
        load_bone_map(path)


def test_two_dofs_on_a_revolute_joint_and_an_axis_not_the_files(tmp_path):
    path = _map(tmp_path, "dofs: [l_elbow_flex] => dofs: [l_elbow_flex, l_shoulder_twist]")
    with pytest.raises(DataFileError, match=r"joints\.l_elbow\.dofs: .*'left_elbow' is revolute: one DOF, got 2"):
        load_bone_map(path)
    path = _map(tmp_path, "l_elbow_flex:      {axis: [-1, 0, 0] => l_elbow_flex:      {axis: [0, 1, 0]")
    with pytest.raises(DataFileError, match=r"dofs\.l_elbow_flex\.axis: expected the axis of .*'left_elbow'"):
        load_bone_map(path)


def test_a_map_without_a_torso_and_a_urdf_with_mesh_collisions(tmp_path):
    path = _map(tmp_path, "shapes: [torso] => shapes: [chest_ball]")
    with pytest.raises(DataFileError, match=r"joints: expected a shape named 'torso'"):
        load_bone_map(path)
    urdf = tmp_path / "mesh.urdf"
    urdf.write_text(URDF.read_bytes().rstrip(b"\x00").decode().replace('<sphere radius = "0.440000" />',
                                                                       '<mesh filename="chest.obj"/>'))
    path = _map(tmp_path, f'"{URDF}" => "{urdf}"')
    with pytest.raises(DataFileError, match=r"mesh\.urdf: link\[chest\]\.collision\[0\]: mesh collision geometry"):
        load_bone_map(path)


def test_not_a_urdf_and_an_unknown_avatar(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot><link name='a'>")
    with pytest.raises(DataFileError, match=r"bad\.urdf:1: not an XML file"):
        load_urdf(bad)
    with pytest.raises(ParamsError, match=r"parameter skeleton: expected 'bundled', an avatar in scenes/avatars"):
        avatar_skeleton(Params(skeleton="no_such_humanoid"))


# -- visual geometry ------------------------------------------------------------------------------

def urdf_with_visuals(tmp_path: Path) -> Path:
    """The humanoid's URDF with a look of its own, as robot files have: every link's
    collision geometry repeated as its <visual> (coloured by a named material), and
    the head a mesh file (package://humanoid_meshes/head.obj, found in a folder of that
    name above the URDF)."""
    import trimesh

    folder = tmp_path / "humanoid_meshes" / "urdf"
    folder.mkdir(parents=True)
    head = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
    head.apply_scale([0.40, 0.46, 0.36])
    head.export(tmp_path / "humanoid_meshes" / "head.obj")
    text = URDF.read_bytes().rstrip(b"\x00").decode()
    text = text.replace("<robot name=\"dumpUrdf\">", "<robot name=\"dumpUrdf\"><material name=\"suit\">"
                        "<color rgba=\"0.2 0.7 0.2 1\"/></material>")
    out, rest = [], text
    while "<collision>" in rest:
        before, _, after = rest.partition("<collision>")
        body, _, rest = after.partition("</collision>")
        if "0.410000" in body:      # the neck link's sphere: the head, as a mesh
            visual = body.replace('<sphere radius = "0.410000" />',
                                  '<mesh filename="package://humanoid_meshes/head.obj"/>')
        else:
            visual = body
        out.append(before + "<collision>" + body + "</collision><visual>" + visual
                   + '<material name="suit"/></visual>')
    (folder / "humanoid.urdf").write_text("".join(out) + rest)
    source = BONE_MAP.read_text().replace('"pybullet_data:humanoid/humanoid.urdf"', '"humanoid.urdf"')
    (folder / "map.yaml").write_text(source)
    return folder / "map.yaml"


def test_a_urdfs_visual_geometry_is_read_in_the_frames_of_ctroads_joints(tmp_path, humanoid):
    dressed = load_bone_map(urdf_with_visuals(tmp_path))
    visuals = {v.name: v for v in dressed.visuals}
    assert len(visuals) == 15 and all(v.rgba == (0.2, 0.7, 0.2, 1.0) for v in visuals.values())
    chest = visuals["chest"]       # the same geometry as the torso's shape, so the same frame
    assert chest.joint == "vl5" and chest.kind == "sphere" and chest.radius == pytest.approx(0.11)
    np.testing.assert_allclose(chest.local, humanoid.shapes["torso"].local, atol=1e-12)
    head = visuals["neck"]
    assert head.kind == "mesh" and head.mesh == tmp_path / "humanoid_meshes" / "head.obj"
    np.testing.assert_allclose(head.mesh_scale, [0.25, 0.25, 0.25])
    assert visuals["left_knee"].joint == "l_knee" and visuals["left_knee"].kind == "capsule"
    (tmp_path / "humanoid_meshes" / "head.obj").unlink()
    with pytest.raises(DataFileError, match=r"humanoid\.urdf: link\[neck\]\.visual\[0\]\.mesh\.filename: no such file"):
        load_bone_map(tmp_path / "humanoid_meshes" / "urdf" / "map.yaml")
