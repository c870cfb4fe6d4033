# A cart crossing the walk from the avatar's left to its right at 1 m/s, 3.2 m ahead,
# and a post to pass on the way. The avatar gets there as the cart does: the global
# planner slows it (the summary's `waits`) until the cart has gone by.
name: moving-cart
description: a cart crossing the walk, and a post
start: {x: 0, z: 0}
finish_distance: 6.0
obstacles:
  - name: cart
    type: box
    size: [0.9, 1.0, 0.6]
    motion:
      type: path
      keys:
        - {t: 1.0, center: [3.0, 0.5, 3.2]}
        - {t: 7.0, center: [-3.0, 0.5, 3.2]}
  - {name: post, type: cylinder, center: [0.45, 1.0, 1.5], radius: 0.05, height: 2.0}
