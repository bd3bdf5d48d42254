"""voxmocap: markerless multi-camera motion capture from voxel reconstructions.

After Mikić, Trivedi, Hunter and Cosman, "Human Body Model Acquisition and Tracking Using
Voxel Data", IJCV 2003. Units are millimetres and radians; the world frame is z up.
"""

from . import _core
from ._core import get_num_threads, set_num_threads

__version__ = _core.__version__

__all__ = [
    "__version__",
    "get_num_threads",
    "set_num_threads",
]
