"""BVH: the captured DeepMimic walk written as a BVH file the way motion-capture tools
write one (a T-pose rest, ZXY Euler channels in degrees, centimetres, the character
facing another axis), read back, and retargeted: the same avatar motion as from the
DeepMimic file itself. And every malformed part named."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from ctroad.avatar import load_skeleton
from ctroad.axes import basis
from ctroad.datafile import DataFileError
from ctroad.motion.bvh import format_bvh, load_bvh
from ctroad.motion.capture import load_deepmimic
from ctroad.motion.library import library_path, load_library
from ctroad.motion.retarget import load_joint_map, retarget
from ctroad.rotations import euler_xyz

pybullet_data = pytest.importorskip("pybullet_data")
WALK = Path(pybullet_data.getDataPath()) / "data" / "motions" / "humanoid3d_walk.txt"
DM_MAP = library_path("deepmimic").parent / "deepmimic_humanoid3d.map.yaml"
SKELETON = load_skeleton()

# The BVH skeleton: (name, DeepMimic joint, parent, offset in cm). Its arms stand out
# sideways at rest (a T-pose) where DeepMimic's and the avatar's hang down.
JOINTS = [("Hips", "root", None, (0, 90, 0)), ("Chest", "chest", "Hips", (0, 20, 0)),
          ("Neck", "neck", "Chest", (0, 25, 0)),
          ("LeftArm", "left_shoulder", "Chest", (18, 20, 0)), ("LeftForeArm", "left_elbow", "LeftArm", (28, 0, 0)),
          ("RightArm", "right_shoulder", "Chest", (-18, 20, 0)),
          ("RightForeArm", "right_elbow", "RightArm", (-28, 0, 0)),
          ("LeftUpLeg", "left_hip", "Hips", (9, -5, 0)), ("LeftLeg", "left_knee", "LeftUpLeg", (0, -42, 0)),
          ("LeftFoot", "left_ankle", "LeftLeg", (0, -40, 0)),
          ("RightUpLeg", "right_hip", "Hips", (-9, -5, 0)), ("RightLeg", "right_knee", "RightUpLeg", (0, -42, 0)),
          ("RightFoot", "right_ankle", "RightLeg", (0, -40, 0))]
#: From the avatar's rest frame of a bone to the T-pose's: an arm hanging down (-y)
#: points out to its side (+x is the left).
T_POSE = {"l_shoulder": [0, 0, 90], "l_elbow": [0, 0, 90], "r_shoulder": [0, 0, -90], "r_elbow": [0, 0, -90]}
AVATAR_JOINT = {"LeftArm": "l_shoulder", "LeftForeArm": "l_elbow", "RightArm": "r_shoulder",
                "RightForeArm": "r_elbow"}
PARENT_AVATAR = {"LeftForeArm": "l_shoulder", "RightForeArm": "r_shoulder"}


def write_bvh(path: Path, forward: str) -> None:
    dm = load_deepmimic(WALK)
    rest = {j: euler_xyz(np.radians(a)) for j, a in T_POSE.items()}
    b = basis(forward)                  # the file's axes into ctroad's
    rows = []
    for name, source, _, _ in JOINTS:
        r = dm.rotations[source]
        c_joint = rest.get(AVATAR_JOINT.get(name), np.eye(3))
        c_parent = rest.get(PARENT_AVATAR.get(name), np.eye(3))
        local = c_parent @ r @ c_joint.T           # what a T-pose skeleton's joint turns by
        rows.append(Rotation.from_matrix(b.T @ local @ b).as_euler("ZXY", degrees=True))
    position = dm.root_position @ b * 100.0        # centimetres, in the file's axes
    hierarchy = [(name, parent, np.array(offset, float) @ b) for name, _, parent, offset in JOINTS]
    frames = np.column_stack([position, *rows])
    path.write_text(format_bvh(hierarchy, frames, dm.times_s[1] - dm.times_s[0]))


def write_map(path: Path, **changes) -> Path:
    data = {"name": "tpose_bvh",
            "joints": {"vl5": ["root", "Chest"], "l_shoulder": ["LeftArm"], "l_elbow": ["LeftForeArm"],
                       "r_shoulder": ["RightArm"], "r_elbow": ["RightForeArm"], "l_hip": ["root", "LeftUpLeg"],
                       "l_knee": ["LeftLeg"], "r_hip": ["root", "RightUpLeg"], "r_knee": ["RightLeg"]},
            "rest": T_POSE, **changes}
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def bvh_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("bvh") / "walk.bvh"
    write_bvh(path, forward="+x")
    return path


def test_a_t_pose_bvh_of_the_walk_retargets_to_what_the_deepmimic_file_does(bvh_file, tmp_path):
    motion = load_bvh(bvh_file, scale=0.01, forward="+x", loop=True)
    dm = load_deepmimic(WALK)
    assert motion.n_frames == dm.n_frames and np.allclose(motion.times_s, dm.times_s, atol=1e-9)
    assert np.allclose(motion.root_position, dm.root_position, atol=1e-9)     # metres, ctroad's axes
    assert set(motion.joints) == {"root"} | {n for n, *_ in JOINTS[1:]}
    ours = retarget(motion, SKELETON, load_joint_map(write_map(tmp_path / "map.yaml"), SKELETON))
    theirs = retarget(dm, SKELETON, load_joint_map(DM_MAP, SKELETON))
    assert np.allclose(ours.values, theirs.values, atol=1e-6)
    # without the rest correction the T-pose's arms would come out raised sideways
    plain = retarget(motion, SKELETON, load_joint_map(write_map(tmp_path / "plain.yaml", rest={}), SKELETON))
    assert plain.fits["l_shoulder"].mean_rad > 0.5 and ours.fits["l_shoulder"].mean_rad < 1e-3
    assert plain.fits["l_shoulder"].clamped_frames == motion.n_frames      # held at a limit throughout


def test_a_library_takes_a_bvh_walk_as_its_goal_and_its_clips(bvh_file, tmp_path):
    write_map(tmp_path / "map.yaml")
    (tmp_path / "lib.yaml").write_text(yaml.safe_dump({
        "name": "bvh_walk", "joint_map": "map.yaml",
        "motions": {"walk": {"file": str(bvh_file), "format": "bvh", "scale": 0.01, "forward": "+x", "loop": True}},
        "arm": ["walk"], "waist": ["walk"], "walk": "walk"}))
    lib = load_library(tmp_path / "lib.yaml", SKELETON)
    captured = load_library(library_path("deepmimic"), SKELETON)
    assert np.allclose(lib.legs.values, captured.legs.values, atol=1e-6)     # the legs' cycle, phase-locked
    assert np.allclose(lib.clips["walk.l"].values, captured.clips["walk.l"].values, atol=1e-6)
    (tmp_path / "lib.yaml").write_text(yaml.safe_dump({
        "joint_map": "map.yaml", "motions": {"walk": {"file": str(bvh_file), "format": "bvh", "forward": "+y"}},
        "arm": ["walk"], "waist": ["walk"]}))
    with pytest.raises(DataFileError, match=r"lib\.yaml:\d+: motions\.walk\.forward: expected one of \+x, -x, "
                                            r"\+z, -z, got '\+y'"):
        load_library(tmp_path / "lib.yaml", SKELETON)


def test_a_map_naming_a_joint_the_bvh_lacks_names_the_map_the_joint_and_the_file(bvh_file, tmp_path):
    motion = load_bvh(bvh_file, forward="+x")
    joint_map = load_joint_map(write_map(tmp_path / "map.yaml", joints={"l_shoulder": ["LeftShoulder"]}), SKELETON)
    with pytest.raises(DataFileError, match=r"map\.yaml: joints\.l_shoulder: the motion .*walk\.bvh has no joint "
                                            r"'LeftShoulder'; its joints: root, Chest"):
        retarget(motion, SKELETON, joint_map)


@pytest.mark.parametrize("edit, message", [
    (lambda t: t.replace("HIERARCHY", "HIERARCHIE", 1), r":1: expected a BVH file starting with HIERARCHY"),
    (lambda t: t.replace("CHANNELS 3 Zrotation Xrotation Yrotation", "CHANNELS 3 Zrotation Xrotation", 1),
     r":\d+: Chest: expected CHANNELS N and N of"),
    (lambda t: t.replace("Frame Time: ", "Frame Time: -", 1), r":\d+: expected a positive frame time"),
    (lambda t: t[:t.rindex("\n", 0, len(t) - 1)] + " 1.0\n", r":\d+: expected 42 finite numbers for frame \d+"),
    (lambda t: t.rsplit("\n", 3)[0] + "\n", r":\d+: unexpected end of file \(expected frame \d+ of \d+\)"),
    (lambda t: t.replace("JOINT Neck", "JOINT Chest", 1), r":\d+: joint 'Chest' is named twice"),
])
def test_each_malformed_part_of_a_bvh_names_its_line(bvh_file, tmp_path, edit, message):
    bad = tmp_path / "bad.bvh"
    bad.write_text(edit(bvh_file.read_text()))
    with pytest.raises(DataFileError, match=r"bad\.bvh" + message):
        load_bvh(bad)
