# A level from a glTF file: every mesh node of scenes/levels/room.glb (walls, a table, a
# shelf, a chair turned on the spot, a lamp hanging at shoulder height) is an obstacle,
# placed by its node's transform. Made with trimesh (/scenes/levels/README.md).
#   ctroad run scenes/level_room.yaml
name: level-room
description: a furnished room from a glTF file, walked along its length
start: {x: 0, z: 0, yaw_deg: 0}
finish_distance: 6.0
time_limit_s: 30
obstacles:
  - {name: room, type: level, file: levels/room.glb}
