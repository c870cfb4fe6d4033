# DeepMind's dm_control humanoid (suite/humanoid.xml, bundled in dm_control/: see its
# README) as a ctroad avatar, read by MuJoCo's own parser (pip install 'ctroad[mjcf]'):
# its bodies, hinge joints (axes and ranges), capsules and spheres from the file; ctroad's
# joint and DOF names on them.
#   ctroad run C --skeleton dm_control_humanoid
name: dm_control-humanoid
mjcf: dm_control/humanoid.xml
forward: "+x"          # MuJoCo's habit: the character faces +x, +z up (its left towards +y)
up: "+z"

# ctroad joint: the file's body it is and the DOFs it turns about. The file hangs
# everything from the torso (its free joint); ctroad's root is the pelvis, so the
# abdomen's joints turn the torso above them (by the opposite angles). Bodies not named
# (lower_waist) move with the nearest named one below the torso (the pelvis); joints
# not named (the abdomen's sideways lean, the hips' abduction and turn, the ankles) are
# held at rest.
joints:
  humanoid_root: {body: pelvis, dofs: [x, z, yaw]}
  vl5:           {body: torso, dofs: [bend, twist]}
  skullbase:     {body: head}
  l_shoulder:    {body: left_upper_arm, dofs: [l_shoulder1, l_shoulder2]}
  l_elbow:       {body: left_lower_arm, dofs: [l_elbow_flex]}
  l_wrist:       {body: left_hand}
  r_shoulder:    {body: right_upper_arm, dofs: [r_shoulder1, r_shoulder2]}
  r_elbow:       {body: right_lower_arm, dofs: [r_elbow_flex]}
  r_wrist:       {body: right_hand}
  l_hip:         {body: left_thigh, dofs: [l_hip_flex]}
  l_knee:        {body: left_shin, dofs: [l_knee_flex]}
  l_ankle:       {body: left_foot}
  r_hip:         {body: right_thigh, dofs: [r_hip_flex]}
  r_knee:        {body: right_shin, dofs: [r_knee_flex]}
  r_ankle:       {body: right_foot}

# ctroad's names for the file's geoms where the planners look a part up by name.
geoms:
  butt: pelvis
  left_upper_arm: l_upper_arm
  left_lower_arm: l_forearm
  left_hand: l_hand
  right_upper_arm: r_upper_arm
  right_lower_arm: r_forearm
  right_hand: r_hand

# The arms have the file's two shoulder hinges and an elbow (ctroad's own avatar has
# three and one): the clips written for ctroad's avatar are retargeted onto them (ctroad
# clips --skeleton dm_control_humanoid reports how closely).
groups:
  root: [x, z, yaw]
  waist: [bend, twist]
  hl: [l_shoulder1, l_shoulder2, l_elbow_flex]
  hr: [r_shoulder1, r_shoulder2, r_elbow_flex]
  legs: [l_hip_flex, l_knee_flex, r_hip_flex, r_knee_flex]

# Each DOF is the file's hinge (its axis and range); `axis` only says which way is
# positive, chosen so that the same values mean what ctroad's avatar's do (bend > 0 leans
# forward, flex > 0 swings a leg forward or bends a knee or an elbow) and the right arm
# mirrors the left (one clip serves either arm).
dofs:
  x:             {type: translation, axis: [1, 0, 0], limits: [-1000, 1000]}
  z:             {type: translation, axis: [0, 0, 1], limits: [-1000, 1000]}
  yaw:           {type: rotation, axis: [0, 1, 0], limits: [-1000, 1000]}
  bend:          {joint: abdomen_y, axis: [1, 0, 0]}
  twist:         {joint: abdomen_z, axis: [0, 1, 0]}
  l_shoulder1:   {joint: left_shoulder1}
  l_shoulder2:   {joint: left_shoulder2}
  l_elbow_flex:  {joint: left_elbow}
  r_shoulder1:   {joint: right_shoulder1, axis: [-0.41, -0.41, -0.82]}   # the file's reversed: mirrors the left
  r_shoulder2:   {joint: right_shoulder2, axis: [0.71, -0.71, 0]}
  r_elbow_flex:  {joint: right_elbow}
  l_hip_flex:    {joint: left_hip_y, axis: [-1, 0, 0]}
  l_knee_flex:   {joint: left_knee, axis: [1, 0, 0]}
  r_hip_flex:    {joint: right_hip_y, axis: [-1, 0, 0]}
  r_knee_flex:   {joint: right_knee, axis: [1, 0, 0]}

# The legs' sinusoids (no captured walk drives them here).
walk_cycle:
  stride_length: 1.2
  hip_amplitude: 0.35
  knee_amplitude: 0.55

# The torso's capsule ends 3 cm short of the shoulder joints (a physics model needs no
# contact there). The planners must see the shoulder girdle: only the waist can take a
# shoulder out of an obstacle's way. From shoulder joint to shoulder joint, as thick as
# the upper arms.
shapes:
  shoulders: {joint: vl5, type: capsule, from: [-0.17, 0.255, 0.01], to: [0.17, 0.255, 0.01], radius: 0.04}
