# DeepMimic's captured clips (they ship in the pybullet package: pip install 'ctroad[capture]')
# retargeted onto ctroad's avatar: the captured walk gives the arms' natural swing and
# the legs' cycle; the captured punch and dance feed the arms' activity graphs beside
# the walk and the hand-written clips that move an arm out of the way.
name: deepmimic
joint_map: deepmimic_humanoid3d.map.yaml
motions:
  walk: {file: "pybullet_data:data/motions/humanoid3d_walk.txt", format: deepmimic}
  punch: {file: "pybullet_data:data/motions/humanoid3d_punch.txt", format: deepmimic}
  dance_a: {file: "pybullet_data:data/motions/humanoid3d_dance_a.txt", format: deepmimic}
arm: [walk, punch, dance_a, raise_arm_forward, raise_arm_sideways, pull_arm_in]
waist: [walk, bend_forward, twist, lean_sideways, duck_and_turn]
walk: walk
