# Scene D (figure 7d): the hardest. Six obstacles, all rotated, a narrower free
# passage (their corners reach in towards the path), and longer to pass.
name: D
description: six rotated obstacles, a narrower passage, longer to pass
start: {x: 0.0, z: 0.0, yaw_deg: 0}
finish_distance: 8.2
time_limit_s: 30
obstacles:
  - {name: table_left, type: box, center: [0.66, 0.475, 1.8], size: [0.8, 0.95, 0.5], rotation_deg: [0, 20, 0]}
  - {name: panel_right, type: box, center: [-0.52, 1.725, 2.6], size: [0.6, 0.95, 0.1], rotation_deg: [0, -15, 0]}
  - {name: beam, type: box, center: [0.0, 1.90, 4.0], size: [2.0, 0.5, 0.15], rotation_deg: [0, 25, 0]}
  - {name: post_left, type: box, center: [0.30, 0.5, 4.9], size: [0.14, 1.0, 0.14], rotation_deg: [0, 45, 0]}
  - {name: panel_left, type: box, center: [0.52, 1.725, 5.6], size: [0.6, 0.95, 0.1], rotation_deg: [0, 15, 0]}
  - {name: table_right, type: box, center: [-0.66, 0.475, 6.3], size: [0.8, 0.95, 0.5], rotation_deg: [0, -20, 0]}
