# Lean the shoulders to one side. With the paper's two waist DOFs (bend, twist)
# a sideways lean is a twist with some bend: the head and the leading shoulder
# move sideways and down. From leaning right, through upright, to leaning left.
name: lean_sideways
group: waist
periodic: false
keys:
  - [0.0, 0.5, -0.8]
  - [0.5, 0.0, 0.0]
  - [1.0, 0.5, 0.8]
