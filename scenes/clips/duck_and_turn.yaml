# Bent forward, turning the upper body from one side to the other: ducking under
# something while a shoulder has to get out of the way. Values are [bend, twist].
name: duck_and_turn
group: waist
periodic: false
keys:
  - [0.0, 0.75, -0.8]
  - [0.5, 0.75, 0.0]
  - [1.0, 0.75, 0.8]
