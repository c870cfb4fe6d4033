# The avatar: an H-Anim (ISO/IEC 19774) skeleton reduced to what ctroad plans and shows.
# Frames follow H-Anim: +y up, the avatar faces +z, +x is its left. Lengths in metres,
# angles in radians. A joint's transform is parent * translate(offset) * each of its
# DOFs in order (rotation about `axis`, or translation along `axis`).
# The 13 upper-body DOFs are in the paper's four groups (root, waist, hl, hr); the
# legs are a fifth group that is animated by the walk cycle, never planned.
name: ctroad-avatar
groups:
  root: [x, z, yaw]
  waist: [bend, twist]
  hl: [l_shoulder_flex, l_shoulder_abduct, l_shoulder_twist, l_elbow_flex]
  hr: [r_shoulder_flex, r_shoulder_abduct, r_shoulder_twist, r_elbow_flex]
  legs: [l_hip_flex, l_knee_flex, r_hip_flex, r_knee_flex]

joints:
  humanoid_root: {parent: null, offset: [0, 0.95, 0], dofs: [x, z, yaw]}
  vl5:           {parent: humanoid_root, offset: [0, 0.10, 0], dofs: [twist, bend]}
  skullbase:     {parent: vl5, offset: [0, 0.50, 0]}
  l_shoulder:    {parent: vl5, offset: [0.20, 0.42, 0], dofs: [l_shoulder_flex, l_shoulder_abduct, l_shoulder_twist]}
  l_elbow:       {parent: l_shoulder, offset: [0, -0.29, 0], dofs: [l_elbow_flex]}
  l_wrist:       {parent: l_elbow, offset: [0, -0.26, 0]}
  r_shoulder:    {parent: vl5, offset: [-0.20, 0.42, 0], dofs: [r_shoulder_flex, r_shoulder_abduct, r_shoulder_twist]}
  r_elbow:       {parent: r_shoulder, offset: [0, -0.29, 0], dofs: [r_elbow_flex]}
  r_wrist:       {parent: r_elbow, offset: [0, -0.26, 0]}
  l_hip:         {parent: humanoid_root, offset: [0.09, -0.05, 0], dofs: [l_hip_flex]}
  l_knee:        {parent: l_hip, offset: [0, -0.43, 0], dofs: [l_knee_flex]}
  l_ankle:       {parent: l_knee, offset: [0, -0.43, 0]}
  r_hip:         {parent: humanoid_root, offset: [-0.09, -0.05, 0], dofs: [r_hip_flex]}
  r_knee:        {parent: r_hip, offset: [0, -0.43, 0], dofs: [r_knee_flex]}
  r_ankle:       {parent: r_knee, offset: [0, -0.43, 0]}

# Signs are chosen so that the same values mean the same motion on both sides:
# flex > 0 swings the arm forward, abduct > 0 raises it sideways (outwards),
# shoulder twist > 0 turns the forearm inwards, elbow flex > 0 bends the forearm up.
dofs:
  x:                 {type: translation, axis: [1, 0, 0], limits: [-1000, 1000]}
  z:                 {type: translation, axis: [0, 0, 1], limits: [-1000, 1000]}
  yaw:               {type: rotation, axis: [0, 1, 0], limits: [-1000, 1000]}
  bend:              {type: rotation, axis: [1, 0, 0], limits: [-0.2, 1.0]}
  twist:             {type: rotation, axis: [0, 1, 0], limits: [-0.9, 0.9]}
  l_shoulder_flex:   {type: rotation, axis: [-1, 0, 0], limits: [-0.9, 2.8]}
  l_shoulder_abduct: {type: rotation, axis: [0, 0, 1], limits: [0.0, 2.8]}
  l_shoulder_twist:  {type: rotation, axis: [0, -1, 0], limits: [-1.0, 1.2]}
  l_elbow_flex:      {type: rotation, axis: [-1, 0, 0], limits: [0.0, 2.4]}
  r_shoulder_flex:   {type: rotation, axis: [-1, 0, 0], limits: [-0.9, 2.8]}
  r_shoulder_abduct: {type: rotation, axis: [0, 0, -1], limits: [0.0, 2.8]}
  r_shoulder_twist:  {type: rotation, axis: [0, 1, 0], limits: [-1.0, 1.2]}
  r_elbow_flex:      {type: rotation, axis: [-1, 0, 0], limits: [0.0, 2.4]}
  l_hip_flex:        {type: rotation, axis: [-1, 0, 0], limits: [-0.8, 1.2]}
  l_knee_flex:       {type: rotation, axis: [1, 0, 0], limits: [0.0, 1.6]}
  r_hip_flex:        {type: rotation, axis: [-1, 0, 0], limits: [-0.8, 1.2]}
  r_knee_flex:       {type: rotation, axis: [1, 0, 0], limits: [0.0, 1.6]}

# Collision shapes, in the frame of the joint they hang from. A shape belongs to the
# group of the nearest joint (itself or an ancestor) that has DOFs.
shapes:
  # As wide as the legs' outer edges (hips at +-0.09, legs 0.06 thick): an arm hanging
  # straight down (its forearm's inner edge at 0.16) clears it by a centimetre.
  pelvis:       {joint: humanoid_root, type: box, center: [0, 0, 0], size: [0.30, 0.20, 0.20]}
  # Roughly the volume the walking legs sweep, as a hand-set box (the top view takes
  # its width). The planners keep clear boxes fitted to the legs at every phase of whatever
  # cycle they play (walk_cycle.leg_sweep), which the legs overrun nowhere.
  stride:       {joint: humanoid_root, type: box, center: [0, -0.52, 0], size: [0.30, 0.86, 0.60]}
  torso:        {joint: vl5, type: box, center: [0, 0.23, 0], size: [0.30, 0.42, 0.20]}
  # The shoulder girdle (H-Anim's sternoclavicular/acromioclavicular region) moves
  # with the waist: only the waist can take a shoulder out of an obstacle's way.
  shoulders:    {joint: vl5, type: capsule, from: [-0.20, 0.42, 0], to: [0.20, 0.42, 0], radius: 0.05}
  neck:         {joint: skullbase, type: capsule, from: [0, -0.04, 0], to: [0, 0.03, 0], radius: 0.05}
  head:         {joint: skullbase, type: sphere, center: [0, 0.12, 0], radius: 0.11}
  l_upper_arm:  {joint: l_shoulder, type: capsule, from: [0, -0.03, 0], to: [0, -0.29, 0], radius: 0.045}
  l_forearm:    {joint: l_elbow, type: capsule, from: [0, 0, 0], to: [0, -0.26, 0], radius: 0.04}
  l_hand:       {joint: l_wrist, type: box, center: [0, -0.09, 0], size: [0.03, 0.18, 0.09]}
  r_upper_arm:  {joint: r_shoulder, type: capsule, from: [0, -0.03, 0], to: [0, -0.29, 0], radius: 0.045}
  r_forearm:    {joint: r_elbow, type: capsule, from: [0, 0, 0], to: [0, -0.26, 0], radius: 0.04}
  r_hand:       {joint: r_wrist, type: box, center: [0, -0.09, 0], size: [0.03, 0.18, 0.09]}

# Pairs of the avatar's own shapes that are never checked against each other:
# they touch by construction at a joint.
self_collision_exclude:
  - [l_upper_arm, shoulders]
  - [l_upper_arm, torso]
  - [r_upper_arm, shoulders]
  - [r_upper_arm, torso]

# The legs' walk cycle, phase-locked to the distance walked (one period = one stride
# of two steps). Angles are amplitudes of sinusoids.
walk_cycle:
  stride_length: 1.2
  hip_amplitude: 0.35
  knee_amplitude: 0.55
