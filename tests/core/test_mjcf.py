"""Humanoids imported from MJCF through MuJoCo's own parser: dm_control's humanoid as the
avatar, posed by ctroad's kinematics where MuJoCo's puts it, and the bad files a user brings."""
from __future__ import annotations

import textwrap

import numpy as np
import pytest

from ctroad.avatar.kinematics import Kinematics
from ctroad.avatar.mjcf import import_mjcf, load_mjcf
from ctroad.avatar.bone_map import load_bone_map
from ctroad.datafile import DataFileError
from ctroad.motion.clips import load_clips
from ctroad.motion.fit_clips import clips_for
from ctroad.params import Params
from ctroad.session.world import avatar_path
from ctroad.sim.runner import run_pass_test

mujoco = pytest.importorskip("mujoco")
DM_CONTROL = avatar_path("dm_control_humanoid")


@pytest.fixture(scope="module")
def dm_control():
    return import_mjcf(DM_CONTROL)


def _random_configurations(skeleton, n, seed=0):
    rng = np.random.default_rng(seed)
    lo = np.array([max(skeleton.dofs[d].lower, -3.0) for d in skeleton.dof_names])
    hi = np.array([min(skeleton.dofs[d].upper, 3.0) for d in skeleton.dof_names])
    return rng.uniform(lo, hi, size=(n, len(lo)))


def _assert_mujoco_poses_match(imp, q):
    """Each body where mj_kinematics puts it for the file's qpos of each configuration."""
    m = load_mjcf(imp.file)
    d = mujoco.MjData(m)
    qpos, poses = imp.qpos(q), imp.file_poses(q)
    for i in range(len(q)):
        d.qpos[:] = qpos[i]
        mujoco.mj_kinematics(m, d)
        for body, pose in poses.items():
            b = m.body(body).id
            np.testing.assert_allclose(pose[i, :3, 3], d.xpos[b], atol=1e-9, err_msg=body)
            np.testing.assert_allclose(pose[i, :3, :3], d.xmat[b].reshape(3, 3), atol=1e-9, err_msg=body)


def test_every_body_is_where_mujocos_kinematics_puts_it(dm_control):
    assert len(dm_control.bodies) == 16
    np.testing.assert_array_equal(dm_control.qpos(np.zeros((1, len(dm_control.skeleton.dof_names))))[0],
                                  load_mjcf(dm_control.file).qpos0)
    _assert_mujoco_poses_match(dm_control, _random_configurations(dm_control.skeleton, 25))


def test_the_humanoid_hangs_from_its_pelvis_and_its_dofs_mean_ctroads(dm_control):
    sk = dm_control.skeleton
    assert sk.joints["vl5"].parent == "humanoid_root" and sk.joints["l_hip"].parent == "humanoid_root"
    # the abdomen's joints turn the torso above them: the file's axes, reversed order
    assert sk.joints["vl5"].dofs == ("bend", "twist")
    kin = Kinematics(sk)
    q = np.zeros((3, len(sk.dof_names)))
    q[1, sk.dof_index["bend"]] = 0.5
    q[1, sk.dof_index["l_hip_flex"]] = 0.5
    q[2, sk.dof_index["l_knee_flex"]] = 0.5
    w = kin.world(q)
    assert w["skullbase"][1, 2, 3] > w["skullbase"][0, 2, 3] + 0.1, "bend > 0 leans forward (+z)"
    assert w["l_knee"][1, 2, 3] > w["l_knee"][0, 2, 3] + 0.1, "hip flex > 0 swings the leg forward"
    assert w["l_ankle"][2, 2, 3] < w["l_knee"][2, 2, 3] - 0.1, "knee flex > 0 bends the shin back"
    # ranges come from the file (degrees there), reversed with the axis
    assert (sk.dofs["bend"].lower, sk.dofs["bend"].upper) == pytest.approx(np.radians([-30, 75]))
    assert (sk.dofs["l_knee_flex"].lower, sk.dofs["l_knee_flex"].upper) == pytest.approx(np.radians([-2, 160]))
    # shapes: the file's capsules and spheres, the feet drawn with the legs
    assert sk.shapes["torso"].kind == "capsule" and sk.shapes["torso"].radius == pytest.approx(0.07)
    assert sk.shapes["l_hand"].kind == "sphere" and sk.shapes["pelvis"].joint == "humanoid_root"
    assert "left_left_foot" in {s.name for s in sk.leg_shapes}


def test_self_collision_exclusions_are_the_pairs_mujoco_never_checks(dm_control):
    ex = dm_control.skeleton.self_exclude
    assert frozenset(("torso", "upper_waist")) in ex, "one body's geoms"
    assert frozenset(("torso", "l_upper_arm")) in ex, "a body and its parent"
    assert frozenset(("l_forearm", "l_hand")) in ex, "welded bodies (the hand has no joint)"
    assert frozenset(("torso", "l_forearm")) not in ex and frozenset(("torso", "l_hand")) not in ex


SYNTHETIC = """
<mujoco>
  <compiler angle="degree"/>
  <default><geom contype="1" conaffinity="1"/></default>
  <worldbody>
    <geom name="floor" type="plane" size="5 5 .1"/>
    <body name="hips" pos="0 0 1">
      <freejoint/>
      <geom name="hips" type="box" size=".15 .1 .08"/>
      <body name="chest" pos="0 0 .2" euler="0 0 5">
        <joint name="spine" type="ball" pos="0 0 -.05"/>
        <geom name="chest" type="ellipsoid" size=".12 .18 .2"/>
        <geom name="ornament" type="sphere" size=".3" contype="0" conaffinity="0"/>
        <body name="arm" pos="0 .2 .1">
          <joint name="shoulder" axis="0 1 0" range="-90 90"/>
          <geom name="arm" type="cylinder" fromto="0 0 0 0 0 -.3" size=".04"/>
          <geom name="cuff" type="sphere" pos="0 0 -.3" size=".05" contype="2" conaffinity="2"/>
        </body>
        <body name="arm2" pos="0 -.2 .1">
          <joint name="shoulder2" axis="0 1 0" range="-90 90"/>
          <geom name="arm2" type="capsule" fromto="0 0 0 0 0 -.3" size=".04"/>
        </body>
      </body>
      <body name="leg" pos="0 .1 -.1">
        <joint name="hip" axis="0 1 0" range="-60 60"/>
        <geom name="leg" type="capsule" fromto="0 0 0 0 0 -.8" size=".06"/>
      </body>
    </body>
  </worldbody>
  <contact><exclude body1="arm" body2="hips"/></contact>
</mujoco>
"""

SYNTHETIC_MAP = """
mjcf: body.xml
joints:
  humanoid_root: {body: hips, dofs: [x, z, yaw]}
  vl5: {body: chest, dofs: [twist, bend, lean]}
  l_shoulder: {body: arm, dofs: [l_flex]}
  r_shoulder: {body: arm2, dofs: [r_flex]}
  l_hip: {body: leg, dofs: [l_hip_flex]}
geoms: {chest: torso, hips: pelvis}
groups: {root: [x, z, yaw], waist: [twist, bend, lean], hl: [l_flex], hr: [r_flex], legs: [l_hip_flex]}
dofs:
  x: {type: translation, axis: [1, 0, 0], limits: [-100, 100]}
  z: {type: translation, axis: [0, 0, 1], limits: [-100, 100]}
  yaw: {type: rotation, axis: [0, 1, 0], limits: [-10, 10]}
  twist: {joint: spine, axis: [0, 1, 0], limits: [-1, 1]}
  bend: {joint: spine, axis: [1, 0, 0], limits: [-1, 1]}
  lean: {joint: spine, axis: [0, 0, 1], limits: [-1, 1]}
  l_flex: {joint: shoulder, axis: [-1, 0, 0]}
  r_flex: {joint: shoulder2}
  l_hip_flex: {joint: hip}
walk_cycle: {stride_length: 1.0, hip_amplitude: 0.3, knee_amplitude: 0.5}
"""


def _write(tmp_path, xml=SYNTHETIC, bone_map=SYNTHETIC_MAP):
    (tmp_path / "body.xml").write_text(textwrap.dedent(xml))
    (tmp_path / "map.yaml").write_text(textwrap.dedent(bone_map))
    return tmp_path / "map.yaml"


def test_a_ball_joint_is_three_dofs_and_every_geom_kind_is_covered(tmp_path):
    imp = import_mjcf(_write(tmp_path))
    sk = imp.skeleton
    assert sk.joints["vl5"].dofs == ("twist", "bend", "lean")
    _assert_mujoco_poses_match(imp, _random_configurations(sk, 20, seed=3))
    torso = sk.shapes["torso"]           # the ellipsoid: the capsule along its longest axis
    assert torso.kind == "capsule" and torso.radius == pytest.approx(0.18) and torso.length == pytest.approx(0.04)
    assert sk.shapes["arm"].kind == "capsule" and sk.shapes["arm"].length == pytest.approx(0.3)
    assert sk.shapes["pelvis"].kind == "box" and sk.shapes["pelvis"].size == pytest.approx([0.3, 0.2, 0.16])
    assert "ornament" not in sk.shapes, "drawn only (contype and conaffinity 0)"
    ex = sk.self_exclude
    assert frozenset(("arm", "pelvis")) in ex, "<exclude>"
    assert frozenset(("cuff", "torso")) in ex, "contype 2 meets conaffinity 1 nowhere"
    assert frozenset(("arm", "torso")) in ex, "a body and its parent"
    assert frozenset(("arm2", "pelvis")) not in ex and frozenset(("arm2", "leg")) not in ex


@pytest.mark.parametrize("xml, bone_map, match", [
    (SYNTHETIC.replace('type="ellipsoid" size=".12 .18 .2"', 'type="mesh" mesh="m"').replace(
        "<worldbody>", '<asset><mesh name="m" vertex="0 0 0 1 0 0 0 1 0 0 0 1"/></asset><worldbody>'),
     SYNTHETIC_MAP, r"geom\[chest\] of body\[chest\]: a mesh is not a collision shape"),
    (SYNTHETIC.replace('<body name="arm"', '<bdy name="arm"'), SYNTHETIC_MAP, r"body.xml: MuJoCo cannot load it.*"),
    (SYNTHETIC, SYNTHETIC_MAP.replace("body: arm,", "body: elbow,"), r"joints\.l_shoulder\.body: .*has no body 'elbow'"),
    (SYNTHETIC, SYNTHETIC_MAP.replace("l_flex: {joint: shoulder,", "l_flex: {joint: hip,"),
     r"joint 'hip' \(of body 'leg'\) does not turn body 'arm'"),
    (SYNTHETIC, SYNTHETIC_MAP.replace("axis: [-1, 0, 0]}", "axis: [0, 0, 1]}"),
     r"dofs\.l_flex\.axis: expected the axis of .*'shoulder'"),
    (SYNTHETIC, SYNTHETIC_MAP.replace("bend: {joint: spine, axis: [1, 0, 0], limits: [-1, 1]}",
                                      "bend: {joint: spine, axis: [1, 0, 0]}"), r"ball joint: give the DOF its axis"),
    (SYNTHETIC, SYNTHETIC_MAP.replace("{chest: torso, hips: pelvis}", "{hips: pelvis}"),
     r"geoms: expected a shape named 'torso'"),
])
def test_bad_files_name_the_file_and_the_element(tmp_path, xml, bone_map, match):
    path = _write(tmp_path, xml, bone_map)
    with pytest.raises(DataFileError, match=match):
        load_bone_map(path)


def test_the_bundled_clips_are_fitted_onto_its_arms_and_walk_scene_c(dm_control):
    sk = dm_control.skeleton
    clips, fits = clips_for(sk, load_clips())
    swing = clips["arm_swing"]
    assert swing.values.shape[1] == 3 and np.array_equal(swing.values[0], swing.values[-1])
    fit = {f.clip: f for f in fits}["arm_swing"]
    assert fit.max_rad < 0.25, "the swing's bones point where ctroad's avatar's do, within the elbow's range"
    assert fits and all(f.group in ("arm", "waist") for f in fits)
    record = run_pass_test("C", 5, 0, "ctroadmap", params=Params(skeleton="dm_control_humanoid"))
    s = record.summary
    assert s["passed"] and s["straight"] and s["collisions_shown"] == 0


def test_a_right_arm_that_does_not_mirror_the_left_is_named(tmp_path):
    text = DM_CONTROL.read_text().replace("mjcf: dm_control/humanoid.xml", f"mjcf: {DM_CONTROL.parent}/dm_control/humanoid.xml")
    (tmp_path / "lopsided.yaml").write_text(text.replace("r_shoulder2:   {joint: right_shoulder2, axis: [0.71, -0.71, 0]}",
                                                         "r_shoulder2:   {joint: right_shoulder2}"))
    with pytest.raises(ValueError, match="right arm's DOFs .* do not mirror"):
        clips_for(import_mjcf(tmp_path / "lopsided.yaml").skeleton, load_clips())
