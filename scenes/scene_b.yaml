# Scene B (figure 7b): the hand and the shoulder meet obstacles at the same moment,
# twice, mirrored: decoupled planning of several parts colliding together.
name: B
description: a hand and a shoulder meet obstacles at the same moment, twice
start: {x: 0.0, z: 0.0, yaw_deg: 0}
finish_distance: 5.5
time_limit_s: 30
obstacles:
  - {name: panel_left, type: box, center: [0.53, 1.725, 2.0], size: [0.6, 0.95, 0.1]}
  - {name: post_right, type: cylinder, center: [-0.27, 0.5, 2.0], radius: 0.07, height: 1.0}
  - {name: panel_right, type: box, center: [-0.53, 1.725, 4.0], size: [0.6, 0.95, 0.1]}
  - {name: table_left, type: box, center: [0.57, 0.475, 4.0], size: [0.76, 0.95, 0.5]}
