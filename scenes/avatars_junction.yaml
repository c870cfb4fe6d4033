# Three avatars at a junction of two 2 m streets: two meet head-on on the north-south
# street while the third crosses from the west. The right of way decides who walks on
# and who gives way; keeping right lets the head-on pair pass.
#   ctroad run scenes/avatars_junction.yaml
name: avatars-junction
description: two avatars meeting head-on at a junction, a third crossing
time_limit_s: 30
avatars:
  - {name: a0, start: {x: 0, z: -4, yaw_deg: 0}, finish_distance: 8.0}
  - {name: a1, start: {x: 0, z: 4, yaw_deg: 180}, finish_distance: 8.0}
  - {name: a2, start: {x: -4, z: 0, yaw_deg: 90}, finish_distance: 8.0}
obstacles:
  - {name: block_ne, type: box, center: [3.0, 1.0, 3.0], size: [4.0, 2.0, 4.0]}
  - {name: block_nw, type: box, center: [-3.0, 1.0, 3.0], size: [4.0, 2.0, 4.0]}
  - {name: block_se, type: box, center: [3.0, 1.0, -3.0], size: [4.0, 2.0, 4.0]}
  - {name: block_sw, type: box, center: [-3.0, 1.0, -3.0], size: [4.0, 2.0, 4.0]}
