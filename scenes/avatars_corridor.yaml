# Two avatars walking towards each other along a 1.4 m corridor, 8 m long: each plans
# around the key frames the other has committed (its near future), so they keep to
# either side and pull their arms in as they pass.
#   ctroad run scenes/avatars_corridor.yaml
name: avatars-corridor
description: two avatars meeting in a 1.4 m corridor
time_limit_s: 30
avatars:
  - {name: a0, start: {x: 0, z: 0, yaw_deg: 0}, finish_distance: 7.0}
  - {name: a1, start: {x: 0, z: 8, yaw_deg: 180}, finish_distance: 7.0}
obstacles:
  - {name: wall_left, type: box, center: [0.8, 1.0, 4.0], size: [0.2, 2.0, 10.0]}
  - {name: wall_right, type: box, center: [-0.8, 1.0, 4.0], size: [0.2, 2.0, 10.0]}
