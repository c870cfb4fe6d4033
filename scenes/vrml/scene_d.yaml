# Scene D with its obstacles in the paper's own format (X3D): the same obstacles as
# scenes/scene_d.yaml, so the same run (tests/core/test_scene.py).
#   ctroad run scenes/vrml/scene_d.yaml
name: D-x3d
description: six rotated obstacles, a narrower passage, longer to pass
start: {x: 0.0, z: 0.0, yaw_deg: 0}
finish_distance: 8.2
time_limit_s: 30
obstacles:
  - {name: d, type: level, file: scene_d.x3d}
