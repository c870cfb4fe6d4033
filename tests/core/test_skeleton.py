"""The skeleton file: the bundled one is what the paper needs; each bad field has its own error."""
from __future__ import annotations

import numpy as np
import pytest

from ctroad.avatar import Kinematics, load_skeleton
from ctroad.datafile import DataFileError

from .conftest import write_yaml


def test_bundled_skeleton_has_the_papers_13_dofs_in_four_groups(skeleton):
    assert [len(skeleton.groups[g]) for g in ("root", "waist", "hl", "hr")] == [3, 2, 4, 4]
    assert skeleton.groups["root"] == ("x", "z", "yaw")
    for joint in ("humanoid_root", "vl5", "skullbase", "l_shoulder", "l_elbow", "l_wrist", "r_shoulder"):
        assert joint in skeleton.joints  # H-Anim names
    for part in ("pelvis", "torso", "head", "l_upper_arm", "l_forearm", "l_hand", "r_hand"):
        assert part in skeleton.shapes
    assert {skeleton.shape_group[s] for s in ("l_upper_arm", "l_forearm", "l_hand")} == {"hl"}
    assert skeleton.shape_group["head"] == "waist"


def test_forward_kinematics_is_vectorised_and_keeps_segment_lengths(skeleton):
    kin = Kinematics(skeleton)
    rng = np.random.default_rng(0)
    lo = np.array([max(d.lower, -3.0) for d in skeleton.dofs.values()])
    hi = np.array([min(d.upper, 3.0) for d in skeleton.dofs.values()])
    order = [skeleton.dof_index[n] for n in skeleton.dofs]
    q = np.zeros((64, len(skeleton.dof_index)))
    q[:, order] = rng.uniform(lo, hi, size=(64, len(lo)))
    batch = kin.world(q)
    # The compiled frames are the product of each joint's offset and DOF transforms.
    reference: dict = {}
    for name, joint in skeleton.joints.items():
        local = kin._joint_local(name, q)
        reference[name] = local if joint.parent is None else reference[joint.parent] @ local
        np.testing.assert_allclose(batch[name], reference[name], atol=1e-12)
    for i in (0, 17, 63):
        single = kin.world(q[i:i + 1])
        for joint in skeleton.joints:
            np.testing.assert_allclose(batch[joint][i], single[joint][0], atol=1e-12)
    upper = np.linalg.norm(batch["l_elbow"][:, :3, 3] - batch["l_shoulder"][:, :3, 3], axis=1)
    fore = np.linalg.norm(batch["r_wrist"][:, :3, 3] - batch["r_elbow"][:, :3, 3], axis=1)
    np.testing.assert_allclose(upper, 0.29)
    np.testing.assert_allclose(fore, 0.26)
    # A group's base frame (compiled, for the planners) is the frame its chain hangs from.
    for group in skeleton.groups:
        parent = kin.group_parent_joint(group)
        expected = np.broadcast_to(np.eye(4), (64, 4, 4)) if parent is None else batch[parent]
        np.testing.assert_allclose(kin.group_base(group, q), expected, atol=1e-12)


def test_arm_conventions_mirror_left_and_right(skeleton):
    kin = Kinematics(skeleton)
    q = np.zeros((1, len(skeleton.dof_index)))
    for side in ("l", "r"):
        q[0, skeleton.dof_index[f"{side}_shoulder_flex"]] = np.pi / 2
    w = kin.world(q)
    # flexing raises both hands forward (+z), at shoulder height
    for side in ("l", "r"):
        wrist = w[f"{side}_wrist"][0, :3, 3]
        assert wrist[2] == pytest.approx(0.55) and wrist[1] == pytest.approx(1.47)
    q[:] = 0
    for side in ("l", "r"):
        q[0, skeleton.dof_index[f"{side}_shoulder_abduct"]] = np.pi / 2
    w = kin.world(q)
    assert w["l_wrist"][0, 0, 3] == pytest.approx(0.75)   # left hand out to the left (+x)
    assert w["r_wrist"][0, 0, 3] == pytest.approx(-0.75)  # right hand out to the right


BAD_SKELETONS = [
    ("unknown top-level key", lambda d: d.update(colour="blue"), "colour: unknown field"),
    ("offset not a vector", lambda d: d["joints"]["l_elbow"].update(offset=[0, "x", 0]), "joints.l_elbow.offset: expected a list of 3 numbers"),
    ("parent unknown", lambda d: d["joints"]["l_elbow"].update(parent="l_knee_typo"), "joints.l_elbow.parent: expected the name of a joint"),
    ("limits inverted", lambda d: d["dofs"]["bend"].update(limits=[1.0, -0.2]), "dofs.bend.limits: expected [lower, upper]"),
    ("dof type", lambda d: d["dofs"]["bend"].update(type="hinge"), "dofs.bend.type: expected one of rotation, translation"),
    ("zero axis", lambda d: d["dofs"]["twist"].update(axis=[0, 0, 0]), "dofs.twist.axis: expected a non-zero axis"),
    ("group with unknown dof", lambda d: d["groups"]["waist"].append("wiggle"), "groups.waist[2]: expected a DOF defined"),
    ("missing group", lambda d: d["groups"].pop("hr"), "groups: missing required group 'hr'"),
    ("shape type", lambda d: d["shapes"]["head"].update(type="cone"), "shapes.head.type: expected one of box, capsule, sphere"),
    ("negative box size", lambda d: d["shapes"]["torso"].update(size=[0.3, -0.4, 0.2]), "shapes.torso.size: expected a list of 3 positive numbers"),
    ("degenerate capsule", lambda d: d["shapes"]["l_forearm"].update(to=[0, 0, 0]), "shapes.l_forearm.to: expected a point different"),
    ("shape on unknown joint", lambda d: d["shapes"]["head"].update(joint="skull"), "shapes.head.joint: expected the name of a joint"),
    ("exclude unknown shape", lambda d: d["self_collision_exclude"].append(["torso", "tail"]), "self_collision_exclude[4][1]: expected a shape name"),
    ("walk cycle missing field", lambda d: d["walk_cycle"].pop("stride_length"), "walk_cycle: missing required field 'stride_length'"),
]


@pytest.mark.parametrize("what,mutate,message", BAD_SKELETONS, ids=[b[0] for b in BAD_SKELETONS])
def test_each_bad_skeleton_field_gets_its_own_error(tmp_path, skeleton_data, what, mutate, message):
    mutate(skeleton_data)
    path = write_yaml(tmp_path, "avatar.yaml", skeleton_data)
    with pytest.raises(DataFileError) as err:
        load_skeleton(path)
    text = str(err.value)
    assert str(path) in text and message in text
    assert err.value.line is not None  # points at a line of the file


def test_unreadable_or_broken_skeleton_file(tmp_path):
    with pytest.raises(DataFileError, match="cannot read file"):
        load_skeleton(tmp_path / "missing.yaml")
    bad = tmp_path / "broken.yaml"
    bad.write_text("joints: [unclosed\n")
    with pytest.raises(DataFileError, match="not valid YAML"):
        load_skeleton(bad)
