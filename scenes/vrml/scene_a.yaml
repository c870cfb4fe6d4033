# Scene A with its obstacles in the paper's own format (WRL): the same obstacles as
# scenes/scene_a.yaml, so the same run (tests/core/test_scene.py).
#   ctroad run scenes/vrml/scene_a.yaml
name: A-wrl
description: four obstacles spread along the path, each met by one body part alone
start: {x: 0.0, z: 0.0, yaw_deg: 0}
finish_distance: 7.0
time_limit_s: 30
obstacles:
  - {name: a, type: level, file: scene_a.wrl}
