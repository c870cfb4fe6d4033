# Scene C (figure 7c): B's obstacles pulled apart along the walk, so contacts of
# different body parts follow one another for longer.
name: C
description: B's obstacles pulled apart, contacts of different parts in close succession
start: {x: 0.0, z: 0.0, yaw_deg: 0}
finish_distance: 6.0
time_limit_s: 30
obstacles:
  - {name: panel_left, type: box, center: [0.53, 1.725, 2.0], size: [0.6, 0.95, 0.1]}
  - {name: post_right, type: cylinder, center: [-0.27, 0.5, 2.6], radius: 0.07, height: 1.0}
  - {name: panel_right, type: box, center: [-0.53, 1.725, 3.3], size: [0.6, 0.95, 0.1]}
  - {name: table_left, type: box, center: [0.57, 0.475, 4.0], size: [0.76, 0.95, 0.5]}
