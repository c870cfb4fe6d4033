# A skinned glTF character (scenes/avatars/skinned_humanoid.glb, made by
# make_skinned_humanoid.py as character tools export one: one mesh bound to a skeleton
# with VRM humanoid bone names) as a ctroad avatar. The skeleton comes from the skin's
# joints, each bone's collision capsule is fitted to the vertices it moves, and the
# renderer draws the skin itself, deformed by linear blend skinning.
#   ctroad run C --skeleton skinned_humanoid --out runs/skinned --video
name: skinned-humanoid
gltf: skinned_humanoid.glb
forward: "+z"

# ctroad joint: the skin's bone it is (VRM humanoid names), the DOFs it turns about,
# and a name for the capsule fitted to its vertices. Bones not named here (chest-less
# here; the head and the hands' children in a fuller rig) move with the nearest named
# bone above them.
joints:
  humanoid_root: {link: hips, dofs: [x, z, yaw], shapes: [pelvis]}
  vl5:           {joint: spine, dofs: [twist, bend], shapes: [torso]}
  skullbase:     {joint: neck, shapes: [neck]}
  l_shoulder:    {joint: leftUpperArm, dofs: [l_shoulder_flex, l_shoulder_abduct, l_shoulder_twist], shapes: [l_upper_arm]}
  l_elbow:       {joint: leftLowerArm, dofs: [l_elbow_flex], shapes: [l_forearm]}
  l_wrist:       {joint: leftHand, shapes: [l_hand]}
  r_shoulder:    {joint: rightUpperArm, dofs: [r_shoulder_flex, r_shoulder_abduct, r_shoulder_twist], shapes: [r_upper_arm]}
  r_elbow:       {joint: rightLowerArm, dofs: [r_elbow_flex], shapes: [r_forearm]}
  r_wrist:       {joint: rightHand, shapes: [r_hand]}
  l_hip:         {joint: leftUpperLeg, dofs: [l_hip_flex], shapes: [l_thigh]}
  l_knee:        {joint: leftLowerLeg, dofs: [l_knee_flex], shapes: [l_shin]}
  l_ankle:       {joint: leftFoot, shapes: [l_foot]}
  r_hip:         {joint: rightUpperLeg, dofs: [r_hip_flex], shapes: [r_thigh]}
  r_knee:        {joint: rightLowerLeg, dofs: [r_knee_flex], shapes: [r_shin]}
  r_ankle:       {joint: rightFoot, shapes: [r_foot]}

groups:
  root: [x, z, yaw]
  waist: [bend, twist]
  hl: [l_shoulder_flex, l_shoulder_abduct, l_shoulder_twist, l_elbow_flex]
  hr: [r_shoulder_flex, r_shoulder_abduct, r_shoulder_twist, r_elbow_flex]
  legs: [l_hip_flex, l_knee_flex, r_hip_flex, r_knee_flex]

# A skin's joints have no axes or limits: these are ctroad's avatar's (scenes/avatar.yaml).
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

# The shoulder girdle, which only the waist can move out of the way (the torso's
# capsule is fitted to the chest, narrower than the shoulders).
shapes:
  shoulders: {joint: vl5, type: capsule, from: [-0.20, 0.42, 0], to: [0.20, 0.42, 0], radius: 0.05}

walk_cycle:
  stride_length: 1.2
  hip_amplitude: 0.35
  knee_amplitude: 0.55
