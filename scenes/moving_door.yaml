# A wall across the walk with a door that swings open towards the avatar (90 degrees
# about its hinge between 1.5 s and 4 s). The avatar holds back until it is open.
name: moving-door
description: a door swinging open towards the avatar
start: {x: 0, z: 0}
finish_distance: 6.0
obstacles:
  - {name: wall_left, type: box, center: [1.5, 1.1, 3.0], size: [2.0, 2.2, 0.1]}
  - {name: wall_right, type: box, center: [-1.5, 1.1, 3.0], size: [2.0, 2.2, 0.1]}
  - name: door
    type: box
    center: [0.0, 1.0, 3.0]
    size: [0.96, 2.0, 0.04]
    motion:
      type: hinge
      point: [-0.5, 0, 3.0]
      axis: [0, 1, 0]
      angles_deg: [0, 90]
      times: [1.5, 4.0]
