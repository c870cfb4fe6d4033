# Lift the arm out to the side, to shoulder height and beyond.
name: raise_arm_sideways
group: arm
periodic: false
keys:
  - [0.0, 0.05, 0.10, 0.0, 0.30]
  - [0.5, 0.05, 1.20, 0.0, 0.25]
  - [1.0, 0.05, 2.40, 0.0, 0.20]
