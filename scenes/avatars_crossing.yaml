# Two avatars crossing at a right angle where two corridors meet: each plans around
# the other's committed key frames, so one slows or waits while the other goes by.
#   ctroad run scenes/avatars_crossing.yaml
name: avatars-crossing
description: two avatars crossing at a right angle
time_limit_s: 30
avatars:
  - {name: a0, start: {x: 0, z: -4, yaw_deg: 0}, finish_distance: 8.0}
  - {name: a1, start: {x: -4, z: 0, yaw_deg: 90}, finish_distance: 8.0}
obstacles:
  - {name: corner_ne, type: box, center: [3.0, 1.0, 3.0], size: [4.0, 2.0, 4.0]}
  - {name: corner_nw, type: box, center: [-3.0, 1.0, 3.0], size: [4.0, 2.0, 4.0]}
  - {name: corner_se, type: box, center: [3.0, 1.0, -3.0], size: [4.0, 2.0, 4.0]}
  - {name: corner_sw, type: box, center: [-3.0, 1.0, -3.0], size: [4.0, 2.0, 4.0]}
