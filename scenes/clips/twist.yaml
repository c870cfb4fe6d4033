# Turn the upper body about the spine, to either side.
name: twist
group: waist
periodic: false
keys:
  - [0.0, 0.0, -0.85]
  - [0.5, 0.0, 0.0]
  - [1.0, 0.0, 0.85]
