"""Build scenes/levels/room.glb: a furnished room of several meshes (walls, a table, a
shelf, a chair turned on the spot, a hanging lamp whose node is scaled), y up, the walk
along +z. The committed file is this script's output:

    python scenes/levels/make_room.py
"""
from pathlib import Path

import numpy as np
import trimesh
from trimesh.transformations import rotation_matrix, translation_matrix

scene = trimesh.Scene()
def add(name, mesh, matrix):
    scene.add_geometry(mesh, node_name=name, geom_name=name, transform=matrix)
add("wall_left", trimesh.creation.box(extents=[0.2, 2.5, 8.0]), translation_matrix([1.2, 1.25, 3.0]))
add("wall_right", trimesh.creation.box(extents=[0.2, 2.5, 8.0]), translation_matrix([-1.2, 1.25, 3.0]))
add("table", trimesh.creation.box(extents=[0.8, 0.75, 1.2]), translation_matrix([-0.78, 0.375, 2.0]))
add("shelf", trimesh.creation.box(extents=[0.3, 1.8, 1.0]), translation_matrix([0.62, 0.9, 3.6]))
add("chair", trimesh.creation.box(extents=[0.45, 0.9, 0.45]),
    translation_matrix([0.62, 0.45, 5.2]) @ rotation_matrix(np.radians(30), [0, 1, 0]))
lamp = trimesh.creation.cylinder(radius=1.0, height=1.0, sections=24)   # unit: the node scales it
add("lamp", lamp, translation_matrix([-0.5, 1.25, 4.4]) @ rotation_matrix(np.radians(90), [1, 0, 0])
    @ np.diag([0.12, 0.12, 0.35, 1.0]))
scene.export(Path(__file__).with_name("room.glb"))
