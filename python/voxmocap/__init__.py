"""voxmocap: markerless multi-camera motion capture from voxel reconstructions.

After Mikić, Trivedi, Hunter and Cosman, "Human Body Model Acquisition and Tracking Using
Voxel Data", IJCV 2003. Units are millimetres and radians; the world frame is z up.
"""

from . import _core
from ._core import get_num_threads, set_num_threads

# Cameras and carving (issue 2)
from .camera import CalibrationError, Camera, load_calibration, save_calibration
from .carving import Carver, VoxelSet, carve, load_voxels

__version__ = _core.__version__

# Body model and filter (issue 3)
from .body import BodyModel  # noqa: E402
from .pose_filter import PoseFilter  # noqa: E402

# Segmentation and video input (issue 6); the segment() function stays in voxmocap.segment
# so that the module name is not shadowed.
from .segment import BackgroundModel, Cleanup  # noqa: E402

# isort: split
# End to end (issue 7)
from .config import Config, load_config  # noqa: E402
from .tracker import FrameResult, Tracker  # noqa: E402

# isort: split
# Labeling and acquisition (issue 5)
from .acquisition import Acquirer  # noqa: E402
from .bayes import BodyLengthNetwork  # noqa: E402
from .labeling import label_voxels  # noqa: E402

__all__ = [
    # Labeling and acquisition (issue 5)
    "Acquirer",
    "BodyLengthNetwork",
    "label_voxels",
    "BodyModel",
    "PoseFilter",
    "__version__",
    # Cameras and carving (issue 2)
    "Camera",
    "CalibrationError",
    "load_calibration",
    "save_calibration",
    "Carver",
    "VoxelSet",
    "carve",
    "load_voxels",
    "get_num_threads",
    "set_num_threads",
    # Segmentation and video input (issue 6)
    "BackgroundModel",
    "Cleanup",
    # End to end (issue 7)
    "Config",
    "FrameResult",
    "Tracker",
    "load_config",
]
