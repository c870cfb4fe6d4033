# A lamp swinging to and fro on a 2 m cord (a pendulum, 20 degrees either way every
# 1.5 s) beside the walk at the height of the left hand. Only the arm meets it: the
# arm makes room and the root walks as if the lamp were not there.
name: moving-lamp
description: a lamp swinging beside the walk at the height of the left hand
start: {x: 0, z: 0}
finish_distance: 5.0
obstacles:
  - name: lamp
    type: cylinder
    center: [0.38, 0.85, 2.5]
    radius: 0.1
    height: 0.25
    motion:
      type: hinge
      mode: back_and_forth
      point: [0.38, 3.0, 2.5]
      axis: [1, 0, 0]
      angles_deg: [-20, 20]
      times: [0.0, 1.5]
