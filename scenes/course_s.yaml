# An S-shaped course: three legs, a left and a right turn with rounded corners
# (radius 1 m), a post on the inside and a shelf or a crate on the outside of each
# corner, within the arms' reach of the walk. The torso walks the route untouched;
# the arms have to make room at both corners (the canned animation shows 39 frames
# in collision here). Not one of the paper's scenes: an example of a `route`.
name: course-S
description: an S-shaped course with things at both corners
start: {x: 0, z: 0}
route:
  turn_radius_m: 1.0
  points:
    - {x: 0, z: 3}
    - {x: 2.5, z: 3}
    - {x: 2.5, z: 6.5}
obstacles:
  - {name: inner_post_1, type: cylinder, center: [0.505, 1.0, 2.495], radius: 0.05, height: 2.0}
  - {name: outer_shelf_1, type: box, center: [-0.004, 0.9, 3.004], size: [0.3, 0.05, 0.8], rotation_deg: [0, 45, 0]}
  - {name: inner_post_2, type: cylinder, center: [1.995, 1.0, 3.505], radius: 0.05, height: 2.0}
  - {name: outer_crate_2, type: box, center: [2.504, 0.45, 2.996], size: [0.3, 0.9, 0.8], rotation_deg: [0, 45, 0]}
