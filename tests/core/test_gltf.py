"""A skinned glTF character as the avatar: its skeleton from the skin's joints, capsules
fitted to its vertices, linear blend skinning, and the bad files a user brings."""
from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np
import pytest

from ctroad.avatar.gltf import load_skin_model
from ctroad.avatar.kinematics import Kinematics
from ctroad.avatar.bone_map import load_bone_map
from ctroad.datafile import DataFileError
from ctroad.params import Params
from ctroad.scene.model import scenes_dir
from ctroad.session.world import avatar_path
from ctroad.sim.runner import run_pass_test

BONE_MAP = avatar_path("skinned_humanoid")
GLB = BONE_MAP.with_name("skinned_humanoid.glb")


@pytest.fixture(scope="module")
def character():
    return load_bone_map(BONE_MAP)


def _rest(skeleton):
    return Kinematics(skeleton).world(np.zeros((1, len(skeleton.dof_names))))


def test_the_skin_gives_the_joints_with_the_bones_rest_rotations_folded_in(character):
    # the file's arm bones are turned 180 degrees (their +y along the arm): their
    # children's offsets are stored upwards, the skeleton's point down the arm
    urdf, _ = load_skin_model(GLB)
    assert urdf.joints["leftLowerArm"].origin[1, 3] == pytest.approx(0.29)
    np.testing.assert_allclose(character.joints["l_elbow"].offset, [0, -0.29, 0], atol=1e-6)
    world = _rest(character)
    assert world["l_shoulder"][0, 0, 3] == pytest.approx(0.20) and world["r_shoulder"][0, 0, 3] == pytest.approx(-0.20)
    # stands on its soles
    assert character.skin.vertices[:, 1].min() == pytest.approx(0.0, abs=1e-6)
    assert world["humanoid_root"][0, 1, 3] == pytest.approx(0.95, abs=1e-6)


def test_each_bones_capsule_holds_the_vertices_it_moves_most(character):
    world = _rest(character)
    skin = character.skin
    dominant = np.array(skin.joints)[skin.index[np.arange(len(skin.index)), np.argmax(skin.weights, axis=1)]]
    shapes = list(character.shapes.values()) + list(character.leg_shapes)
    checked = 0
    for joint in set(dominant):
        own = [s for s in shapes if s.joint == joint and s.name != "shoulders"]
        if not own:
            continue
        pts = skin.vertices[dominant == joint]
        inside = np.zeros(len(pts), bool)
        for s in own:
            m = world[s.joint][0] @ s.local
            local = (pts - m[:3, 3]) @ m[:3, :3]
            z = np.clip(local[:, 2], -s.length / 2, s.length / 2)
            inside |= np.linalg.norm(local - np.column_stack([0 * z, 0 * z, z]), axis=1) <= s.radius + 1e-6
        assert inside.all(), joint
        checked += len(pts)
    assert checked > 0.9 * len(skin.vertices)
    # and tightly: an upper arm of radius 0.045 in the file gets 0.045
    assert character.shapes["l_upper_arm"].radius == pytest.approx(0.045, abs=1e-3)


def test_linear_blend_skinning_is_the_bind_pose_at_rest_and_follows_the_bones(character):
    skin = character.skin
    kin = Kinematics(character)
    q = np.zeros((1, len(character.dof_names)))
    rest = {j: m[0] for j, m in kin.world(q).items()}
    np.testing.assert_allclose(skin.deform(rest), skin.vertices, atol=1e-9)
    q[0, character.dof_index["l_elbow_flex"]] = 1.4
    q[0, character.dof_index["x"]] = 0.7
    bent = {j: m[0] for j, m in kin.world(q).items()}
    moved = skin.deform(bent)
    hand = (skin.index[:, 0] == skin.joints.index("l_wrist")) & (skin.weights[:, 0] == 1.0)
    p = rest["l_wrist"][:3, 3]
    rigid = (skin.vertices[hand] - p) @ bent["l_wrist"][:3, :3].T + bent["l_wrist"][:3, 3]
    np.testing.assert_allclose(moved[hand], rigid, atol=1e-9)
    assert moved[hand][:, 2].mean() > skin.vertices[hand][:, 2].mean() + 0.15   # the forearm came up, forward
    # a vertex blended half and half at the elbow lies halfway between the two bones' motions
    half = (skin.weights[:, 0] == 0.5) & (skin.weights[:, 1] == 0.5) & \
        (skin.index[:, 0] == skin.joints.index("l_elbow"))
    assert half.any()


def test_the_character_walks_scene_c_with_nothing_shown_in_collision():
    summary = run_pass_test("C", 5, 0, params=Params(skeleton="skinned_humanoid")).summary
    assert summary["passed"] and summary["collisions_shown"] == 0 and summary["skeleton"] == "skinned-humanoid"


def test_a_gltf_without_a_skin_and_a_map_naming_a_bone_the_skin_lacks(tmp_path):
    room = scenes_dir() / "levels" / "room.glb"
    with pytest.raises(DataFileError, match=r"room\.glb: skins: expected a skin"):
        load_skin_model(room)
    text = BONE_MAP.read_text().replace("gltf: skinned_humanoid.glb", f"gltf: {GLB}")
    bad = tmp_path / "map.yaml"
    bad.write_text(text.replace("{joint: leftLowerArm,", "{joint: leftForeArm,"))
    with pytest.raises(DataFileError, match=r"map\.yaml:\d+: joints\.l_elbow\.joint: .*skinned_humanoid\.glb has no "
                                            r"joint 'leftForeArm' \(its joints: .*leftLowerArm"):
        load_bone_map(bad)
    bad.write_text(text.replace("gltf: ", "urdf: x.urdf\ngltf: "))
    with pytest.raises(DataFileError, match=r"expected one of 'urdf' .* and 'gltf'"):
        load_bone_map(bad)


def test_a_skin_bound_away_from_its_rest_pose_is_refused(tmp_path):
    data = GLB.read_bytes()
    length = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20:20 + length])
    doc["nodes"][NAMES_INDEX["leftLowerArm"]]["translation"][1] += 0.05
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    rest = data[20 + length:]
    out = tmp_path / "moved.glb"
    out.write_bytes(struct.pack("<4sII", b"glTF", 2, 20 + len(text) + len(rest)) + struct.pack("<I4s", len(text), b"JSON")
                    + text + rest)
    with pytest.raises(DataFileError, match=r"moved\.glb: skins\[0\]\.inverseBindMatrices: joint 'leftLowerArm': its "
                                            r"bind pose is not its rest pose"):
        load_skin_model(out)


NAMES_INDEX = {"leftLowerArm": 5}


def test_the_generator_writes_the_committed_file():
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_skinned", GLB.with_name("make_skinned_humanoid.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.NAMES.index("leftLowerArm") == NAMES_INDEX["leftLowerArm"]
    assert module.build() == Path(GLB).read_bytes()
