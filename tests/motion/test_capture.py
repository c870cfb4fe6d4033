"""Captured motion: DeepMimic's clips read, retargeted onto the avatar through a joint
map, cut into clips and goals by a library file; and every bad file named."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings, strategies as st

from ctroad.avatar import load_skeleton
from ctroad.avatar.kinematics import Kinematics
from ctroad.datafile import DataFileError
from ctroad.motion.capture import CapturedMotion, load_deepmimic
from ctroad.motion.library import LEFT_ARM_FORWARD_PHASE, library_path, load_library
from ctroad.motion.retarget import compose, load_joint_map, retarget
from ctroad.rotations import rotation_angles

pybullet_data = pytest.importorskip("pybullet_data")
MOTIONS = Path(pybullet_data.getDataPath()) / "data" / "motions"
WALK = MOTIONS / "humanoid3d_walk.txt"
MAP = library_path("deepmimic").parent / "deepmimic_humanoid3d.map.yaml"
SKELETON = load_skeleton()


@pytest.fixture(scope="module")
def walk():
    return retarget(load_deepmimic(WALK), SKELETON, load_joint_map(MAP, SKELETON))


def test_the_elbows_and_knees_come_through_the_change_of_axes_unchanged(walk):
    """DeepMimic's elbow bends about its z (the character faces +x), ctroad's about -x
    (it faces +z): the same angle must come out; its knees bend the other way round."""
    frames = np.array(json.loads(WALK.read_text())["Frames"])
    col = {d: SKELETON.dof_index[d] for d in SKELETON.dof_names}
    assert np.allclose(walk.values[:, col["l_elbow_flex"]], frames[:, 43], atol=1e-6)
    assert np.allclose(walk.values[:, col["r_elbow_flex"]], frames[:, 29], atol=1e-6)
    assert np.allclose(walk.values[:, col["l_knee_flex"]], -frames[:, 34], atol=1e-6)
    assert walk.fits["l_elbow"].max_rad < 1e-6 and walk.fits["l_shoulder"].max_rad < 1e-6


def test_a_captured_walk_swings_each_arm_against_the_opposite_leg(walk):
    """Retargeted right: when the left arm is furthest forward the right leg is ahead,
    and the arms swing in opposition."""
    v = {d: walk.values[:, SKELETON.dof_index[d]] for d in SKELETON.dof_names}
    i = int(np.argmax(v["l_shoulder_flex"]))
    assert v["r_hip_flex"][i] > 0.2 > v["l_hip_flex"][i]
    assert np.corrcoef(v["l_shoulder_flex"], v["r_shoulder_flex"])[0, 1] < -0.8
    assert np.corrcoef(v["l_shoulder_flex"], v["r_hip_flex"])[0, 1] > 0.5


@settings(max_examples=12, deadline=None)
@given(st.data())
def test_retargeting_a_pose_the_avatar_can_make_gives_it_back(data):
    """A motion made from the avatar's own joint rotations (DOF values within limits)
    retargets to the same rotations, within the limits, with no error."""
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    n = 12
    q = np.zeros((n, len(SKELETON.dof_index)))
    for d, dof in SKELETON.dofs.items():
        if dof.kind == "rotation" and d not in ("yaw",):
            q[:, SKELETON.dof_index[d]] = rng.uniform(dof.lower, dof.upper, n)
    kin = Kinematics(SKELETON)
    rotations = {}
    joint_map = load_joint_map(MAP, SKELETON)
    for joint in joint_map.joints:
        rotations[joint] = kin._joint_local(joint, q)[:, :3, :3]
    rotations["root"] = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
    motion = CapturedMotion("own", "test", np.arange(n) / 30.0, np.zeros((n, 3)), rotations, False)
    own = type(joint_map)("own", "test", {j: (j,) if j not in ("vl5",) else ("root", j) for j in joint_map.joints})
    got = retarget(motion, SKELETON, own)
    for joint in own.joints:
        dofs = SKELETON.joints[joint].dofs
        axes = [SKELETON.dofs[d].axis for d in dofs]
        cols = [SKELETON.dof_index[d] for d in dofs]
        made = compose(axes, got.values[:, cols])
        assert rotation_angles(np.swapaxes(made, 1, 2) @ rotations[joint]).max() < 1e-5, joint
        lower = np.array([SKELETON.dofs[d].lower for d in dofs])
        upper = np.array([SKELETON.dofs[d].upper for d in dofs])
        assert np.all(got.values[:, cols] >= lower - 1e-9) and np.all(got.values[:, cols] <= upper + 1e-9)


def test_the_library_plays_the_captured_walk_phase_locked_by_the_bundled_convention():
    lib = load_library(library_path("deepmimic"), SKELETON)
    hl, phase = lib.swing["hl"]
    fine = np.linspace(0, 1, 721)
    assert phase == 0.0 and abs(fine[np.argmax(hl.sample(fine)[:, 0])] - LEFT_ARM_FORWARD_PHASE) < 0.01
    legs = lib.legs.sample(fine)                   # the right leg leads when the left arm does
    i = int(np.argmax(hl.sample(fine)[:, 0]))
    names = SKELETON.groups["legs"]
    assert legs[i, names.index("r_hip_flex")] > legs[i, names.index("l_hip_flex")]
    assert {"walk.l", "walk.r", "punch.l", "punch.r", "raise_arm_forward"} <= set(lib.arm)
    assert "walk.waist" in lib.waist
    assert "l_hip" in lib.report() and "error mean" in lib.report()


# -- bad files -------------------------------------------------------------------------------


def _write(tmp_path: Path, name: str, data) -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False) if name.endswith(".yaml") else json.dumps(data))
    return path


def _library(tmp_path: Path, **changes) -> Path:
    data = yaml.safe_load(library_path("deepmimic").read_text())
    data["joint_map"] = str(MAP)
    data.update(changes)
    return _write(tmp_path, "lib.yaml", data)


def test_a_map_naming_a_joint_the_motion_lacks_names_both_files(tmp_path):
    data = yaml.safe_load(MAP.read_text())
    data["joints"]["l_shoulder"] = ["left_clavicle"]
    bad = _write(tmp_path, "map.yaml", data)
    with pytest.raises(DataFileError, match=r"map\.yaml: joints\.l_shoulder: the motion .*humanoid3d_walk.txt has no joint 'left_clavicle'"):
        retarget(load_deepmimic(WALK), SKELETON, load_joint_map(bad, SKELETON))


def test_a_map_naming_a_joint_the_avatar_lacks_is_refused(tmp_path):
    data = yaml.safe_load(MAP.read_text())
    data["joints"]["l_wrist_twist"] = ["left_elbow"]
    with pytest.raises(DataFileError, match=r"joints\.l_wrist_twist: the avatar .* has no joint"):
        load_joint_map(_write(tmp_path, "map.yaml", data), SKELETON)


def test_a_map_that_leaves_a_group_empty_names_the_library_and_the_dofs(tmp_path):
    data = yaml.safe_load(MAP.read_text())
    del data["joints"]["r_shoulder"]
    lib = _library(tmp_path, joint_map=str(_write(tmp_path, "map.yaml", data)))
    with pytest.raises(DataFileError, match=r"lib\.yaml:\d+: arm\[0\]: motion 'walk': the joint map sets no value for "
                                            r"r_shoulder_flex, r_shoulder_abduct, r_shoulder_twist"):
        load_library(lib, SKELETON)


@pytest.mark.parametrize("frames, match", [
    ([[0.033] + [0.0] * 42, [0.0] * 44], r"Frames\[0\]: expected 44 finite numbers .* got 43 values"),
    ([[0.033] + [0.0] * 43, [0.0] * 44], r"Frames\[0\]\[4\]: expected root's rotation as a unit quaternion"),
    ([[0.0] + [0.0, 0.8, 0.0] + [1, 0, 0, 0] * 3 + [1, 0, 0, 0, 0] + [1, 0, 0, 0] * 2 + [0]
      + [1, 0, 0, 0, 0] + [1, 0, 0, 0] * 2 + [0]] * 2, r"Frames\[0\]\[0\]: expected a positive frame duration"),
])
def test_a_malformed_deepmimic_file_names_the_frame(tmp_path, frames, match):
    with pytest.raises(DataFileError, match=match):
        load_deepmimic(_write(tmp_path, "bad.txt", {"Loop": "wrap", "Frames": frames}))


def test_library_errors_name_the_field(tmp_path):
    with pytest.raises(DataFileError, match=r"arm\[1\]: expected one of the motions"):
        load_library(_library(tmp_path, arm=["walk", "moonwalk"]), SKELETON)
    with pytest.raises(DataFileError, match=r"walk: expected a motion that loops"):
        load_library(_library(tmp_path, walk="punch"), SKELETON)
    with pytest.raises(DataFileError, match=r"motions\.walk\.file: no such file"):
        load_library(_library(tmp_path, motions={"walk": {"file": "nowhere.txt", "format": "deepmimic"}}), SKELETON)
