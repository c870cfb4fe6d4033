# Scene C with its obstacles in the paper's own format (WRL): the same obstacles as
# scenes/scene_c.yaml, so the same run (tests/core/test_scene.py).
#   ctroad run scenes/vrml/scene_c.yaml
name: C-wrl
description: B's obstacles pulled apart, contacts of different parts in close succession
start: {x: 0.0, z: 0.0, yaw_deg: 0}
finish_distance: 6.0
time_limit_s: 30
obstacles:
  - {name: c, type: level, file: scene_c.wrl}
