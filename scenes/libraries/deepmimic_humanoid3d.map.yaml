# DeepMimic's humanoid3d (pybullet_data/humanoid/humanoid.urdf) onto ctroad's avatar.
# Each avatar joint takes the product of these source joints' rotations (parent first).
# Both skeletons hang their limbs straight down at rest, so no rest-pose correction is
# needed. `root` is the source root's tilt (its heading is the planner's).
name: deepmimic_humanoid3d
joints:
  vl5: [root, chest]
  l_shoulder: [left_shoulder]
  l_elbow: [left_elbow]
  r_shoulder: [right_shoulder]
  r_elbow: [right_elbow]
  l_hip: [root, left_hip]
  l_knee: [left_knee]
  r_hip: [root, right_hip]
  r_knee: [right_knee]
