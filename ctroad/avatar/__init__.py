"""The avatar: skeleton data, forward kinematics and the legs' walk cycle."""
from ctroad.avatar.skeleton import Dof, Joint, Shape, Skeleton, load_skeleton, default_skeleton_path
from ctroad.avatar.kinematics import Kinematics

__all__ = ["Dof", "Joint", "Shape", "Skeleton", "load_skeleton", "default_skeleton_path", "Kinematics"]
