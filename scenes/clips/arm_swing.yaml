# The natural arm swing of walking: one period = one stride. Values are
# [shoulder_flex, shoulder_abduct, shoulder_twist, elbow_flex] in radians, the
# same for either arm (the skeleton's axes mirror the right arm); the right arm
# plays it half a period later. Phase 0.25: this arm is furthest forward.
name: arm_swing
group: arm
periodic: true
keys:
  - [0.0,   0.05,   0.1, 0.0, 0.30]
  - [0.125, 0.3328, 0.1, 0.0, 0.4061]
  - [0.25,  0.45,   0.1, 0.0, 0.45]
  - [0.375, 0.3328, 0.1, 0.0, 0.4061]
  - [0.5,   0.05,   0.1, 0.0, 0.30]
  - [0.625, -0.2328, 0.1, 0.0, 0.1939]
  - [0.75,  -0.35,  0.1, 0.0, 0.15]
  - [0.875, -0.2328, 0.1, 0.0, 0.1939]
  - [1.0,   0.05,   0.1, 0.0, 0.30]
