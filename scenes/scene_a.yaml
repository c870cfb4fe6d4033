# Scene A (the paper's figure 7a): four obstacles spread evenly along the path,
# each met by one body part alone. The torso fits past every one of them; walking
# through with the canned arm swing collides with all four.
name: A
description: four obstacles spread along the path, each met by one body part alone
start: {x: 0.0, z: 0.0, yaw_deg: 0}
finish_distance: 7.0
time_limit_s: 30
obstacles:
  # hip-high table on the left: the swinging left hand and forearm hit it
  - {name: table_left, type: box, center: [0.57, 0.475, 1.6], size: [0.76, 0.95, 0.6]}
  # a beam across the path at head height: the head hits it (bend the waist)
  - {name: beam, type: box, center: [0.0, 1.90, 3.0], size: [2.0, 0.5, 0.15]}
  # a post on the right, up to hand height: the right hand hits it
  - {name: post_right, type: cylinder, center: [-0.27, 0.5, 4.4], radius: 0.07, height: 1.0}
  # a hanging panel on the left at shoulder height: the left shoulder hits it (twist the waist)
  - {name: panel_left, type: box, center: [0.53, 1.725, 5.8], size: [0.6, 0.95, 0.1]}
