# Bend the upper body forward at the waist. Values are [bend, twist].
name: bend_forward
group: waist
periodic: false
keys:
  - [0.0, 0.0, 0.0]
  - [1.0, 0.9, 0.0]
