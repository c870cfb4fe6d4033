# Lift the arm forward from hanging to above the head.
name: raise_arm_forward
group: arm
periodic: false
keys:
  - [0.0, 0.05, 0.1, 0.0, 0.30]
  - [0.5, 1.30, 0.1, 0.0, 0.45]
  - [1.0, 2.60, 0.1, 0.0, 0.30]
