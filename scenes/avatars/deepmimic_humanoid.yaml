# DeepMimic's humanoid (the URDF that ships in the pybullet package: pip install
# 'ctroad[capture]') as a ctroad avatar: its joints, offsets and collision shapes (spheres,
# capsules, boxes) from the file, scaled to metres the way DeepMimic loads it (x 0.25);
# ctroad's joint and DOF names on them, so the clips, the goal functions and the map of
# DeepMimic's captured motion (scenes/libraries) apply unchanged.
#   ctroad run --skeleton scenes/avatars/deepmimic_humanoid.yaml --scene C
name: deepmimic-humanoid
urdf: "pybullet_data:humanoid/humanoid.urdf"
scale: 0.25
forward: "+x"          # the file's character faces +x, +y up (its right side towards +z)

# ctroad joint: the file's joint whose child link it is, the DOFs it turns about (in this
# order), and names for that link's collision shapes. The root names a link.
joints:
  humanoid_root: {link: root, dofs: [x, z, yaw], shapes: [pelvis]}
  vl5:           {joint: chest, dofs: [twist, bend], shapes: [torso]}
  skullbase:     {joint: neck, shapes: [head]}
  l_shoulder:    {joint: left_shoulder, dofs: [l_shoulder_flex, l_shoulder_abduct, l_shoulder_twist], shapes: [l_upper_arm]}
  l_elbow:       {joint: left_elbow, dofs: [l_elbow_flex], shapes: [l_forearm]}
  l_wrist:       {joint: left_wrist, shapes: [l_hand]}
  r_shoulder:    {joint: right_shoulder, dofs: [r_shoulder_flex, r_shoulder_abduct, r_shoulder_twist], shapes: [r_upper_arm]}
  r_elbow:       {joint: right_elbow, dofs: [r_elbow_flex], shapes: [r_forearm]}
  r_wrist:       {joint: right_wrist, shapes: [r_hand]}
  l_hip:         {joint: left_hip, dofs: [l_hip_flex], shapes: [l_thigh]}
  l_knee:        {joint: left_knee, dofs: [l_knee_flex], shapes: [l_shin]}
  l_ankle:       {joint: left_ankle, shapes: [l_foot]}
  r_hip:         {joint: right_hip, dofs: [r_hip_flex], shapes: [r_thigh]}
  r_knee:        {joint: right_knee, dofs: [r_knee_flex], shapes: [r_shin]}
  r_ankle:       {joint: right_ankle, shapes: [r_foot]}

groups:
  root: [x, z, yaw]
  waist: [bend, twist]
  hl: [l_shoulder_flex, l_shoulder_abduct, l_shoulder_twist, l_elbow_flex]
  hr: [r_shoulder_flex, r_shoulder_abduct, r_shoulder_twist, r_elbow_flex]
  legs: [l_hip_flex, l_knee_flex, r_hip_flex, r_knee_flex]

# The file's spherical joints (chest, shoulders, hips) give no axes or limits: these are
# ctroad's avatar's (scenes/avatar.yaml), so the same values mean the same motion. The
# elbows' and knees' axes are the file's (checked on loading; a knee's is reversed),
# their limits ctroad's (the file lets an elbow fold by pi).
dofs:
  x:                 {type: translation, axis: [1, 0, 0], limits: [-1000, 1000]}
  z:                 {type: translation, axis: [0, 0, 1], limits: [-1000, 1000]}
  yaw:               {type: rotation, axis: [0, 1, 0], limits: [-1000, 1000]}
  bend:              {axis: [1, 0, 0], limits: [-0.2, 1.0]}
  twist:             {axis: [0, 1, 0], limits: [-0.9, 0.9]}
  l_shoulder_flex:   {axis: [-1, 0, 0], limits: [-0.9, 2.8]}
  l_shoulder_abduct: {axis: [0, 0, 1], limits: [0.0, 2.8]}
  l_shoulder_twist:  {axis: [0, -1, 0], limits: [-1.0, 1.2]}
  l_elbow_flex:      {axis: [-1, 0, 0], limits: [0.0, 2.4]}
  r_shoulder_flex:   {axis: [-1, 0, 0], limits: [-0.9, 2.8]}
  r_shoulder_abduct: {axis: [0, 0, -1], limits: [0.0, 2.8]}
  r_shoulder_twist:  {axis: [0, 1, 0], limits: [-1.0, 1.2]}
  r_elbow_flex:      {axis: [-1, 0, 0], limits: [0.0, 2.4]}
  l_hip_flex:        {axis: [-1, 0, 0], limits: [-0.8, 1.2]}
  l_knee_flex:       {axis: [1, 0, 0], limits: [0.0, 1.6]}
  r_hip_flex:        {axis: [-1, 0, 0], limits: [-0.8, 1.2]}
  r_knee_flex:       {axis: [1, 0, 0], limits: [0.0, 1.6]}

# The legs' sinusoids when no captured walk drives them (clip_library=bundled); with
# clip_library=deepmimic the captured walk plays here.
walk_cycle:
  stride_length: 1.2
  hip_amplitude: 0.35
  knee_amplitude: 0.55

# The file's torso is a sphere that leaves the shoulder girdle uncovered (a physics model
# needs no contact there). The planners must see it: only the waist can take a shoulder
# out of an obstacle's way (an arm turns about its shoulder, it cannot move it). From
# shoulder joint to shoulder joint, as thick as the upper arms.
shapes:
  shoulders: {joint: vl5, type: capsule, from: [-0.183, 0.244, -0.024], to: [0.183, 0.244, -0.024], radius: 0.045}
