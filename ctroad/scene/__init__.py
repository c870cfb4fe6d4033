"""Scenes as data: obstacles, the start pose, the finish line, the time limit."""
from ctroad.scene.model import Scene, load_scene, resolve_scene, SCENE_NAMES
from ctroad.scene.obstacle import Obstacle

__all__ = ["Obstacle", "Scene", "load_scene", "resolve_scene", "SCENE_NAMES"]
