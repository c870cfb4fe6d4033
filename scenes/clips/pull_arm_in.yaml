# Fold the arm in: elbow bent, forearm turned in front of the body, hand up.
name: pull_arm_in
group: arm
periodic: false
keys:
  - [0.0, 0.05, 0.10, 0.0, 0.30]
  - [0.5, 0.20, 0.05, 0.3, 1.20]
  - [1.0, 0.35, 0.00, 0.6, 2.10]
