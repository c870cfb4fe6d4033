"""Collision checking: the one module every planner and the playback guard go through."""
from ctroad.collision.checker import CollisionChecker, Contact

__all__ = ["CollisionChecker", "Contact"]
