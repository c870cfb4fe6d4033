# Scene B with its obstacles in the paper's own format (WRL): the same obstacles as
# scenes/scene_b.yaml, so the same run (tests/core/test_scene.py).
#   ctroad run scenes/vrml/scene_b.yaml
name: B-wrl
description: a hand and a shoulder meet obstacles at the same moment, twice
start: {x: 0.0, z: 0.0, yaw_deg: 0}
finish_distance: 5.5
time_limit_s: 30
obstacles:
  - {name: b, type: level, file: scene_b.wrl}
