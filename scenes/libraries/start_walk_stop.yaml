# A capture as it comes: start_walk_stop.bvh stands, starts walking, walks, stops and
# stands (made by make_start_walk_stop.py from DeepMimic's captured walk). It does not
# loop, so the walk is one stride cut from it (stride: auto: the pair of frames a cycle
# apart that match best; ctroad clips start_walk_stop reports which and the seam's
# residual), from the span where the person is on their feet.
name: start_walk_stop
joint_map: deepmimic_humanoid3d.map.yaml
motions:
  walk: {file: start_walk_stop.bvh, format: bvh, scale: 0.01, forward: +z, seconds: [0.5, 9.5], stride: auto}
arm: [walk, raise_arm_forward, raise_arm_sideways, pull_arm_in]
waist: [walk, bend_forward, twist, lean_sideways, duck_and_turn]
walk: walk
