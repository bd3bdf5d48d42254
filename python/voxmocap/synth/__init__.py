"""The synthetic studio: subjects, motions, cameras, exact silhouettes and ground truth.

``make_sequence`` writes a DESIGN.md sequence folder from a procedural motion (``MOTIONS``,
defined in the tracker's state so that true angles exist) or a BVH clip retargeted onto one of
the ``SUBJECTS`` (presets spanning the five people of Sec. 8), seen by ``default_rig``.
"""

from .bvh import BvhClip, read_bvh, retarget
from .motions import MOTIONS, make_motion
from .render import Renderer
from .rig import default_rig, rig_parameters
from .studio import SubjectModel, body_voxels, label_points, make_sequence
from .subjects import PRESETS, SUBJECTS, SubjectSpec, get_subject, tracker_dimensions

__all__ = [
    "MOTIONS",
    "PRESETS",
    "SUBJECTS",
    "BvhClip",
    "Renderer",
    "SubjectModel",
    "SubjectSpec",
    "body_voxels",
    "default_rig",
    "get_subject",
    "label_points",
    "make_motion",
    "make_sequence",
    "read_bvh",
    "retarget",
    "rig_parameters",
    "tracker_dimensions",
]
