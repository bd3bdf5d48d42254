"""voxmocap: markerless multi-camera motion capture from voxel reconstructions.

After Mikić, Trivedi, Hunter and Cosman, "Human Body Model Acquisition and Tracking Using
Voxel Data", IJCV 2003. Units are millimetres and radians; the world frame is z up.

Top-level names are imported on first use (PEP 562), so ``import voxmocap`` and the command
line start quickly; ``from voxmocap import Tracker`` works as usual.
"""

from __future__ import annotations

import importlib
import os

# OpenMP threads that wait for work by sleeping, not spinning: on a machine with other busy
# processes (a capture loop, a viewer) spinning threads made two threads slower than one
# (bench/README.md, "End to end"). Read when the OpenMP runtime starts, i.e. on the import
# of _core below; an explicit OMP_WAIT_POLICY in the environment wins.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from . import _core  # noqa: E402
from ._core import get_num_threads, set_num_threads  # noqa: E402

__version__ = _core.__version__

# public name -> the module that defines it
_LAZY = {
    # cameras and carving (Sec. 4)
    "Camera": ".camera",
    "CalibrationError": ".camera",
    "load_calibration": ".camera",
    "save_calibration": ".camera",
    "Carver": ".carving",
    "VoxelSet": ".carving",
    "carve": ".carving",
    "load_voxels": ".carving",
    # body model and filter (Sec. 5, 6.1)
    "BodyModel": ".body",
    "PoseFilter": ".pose_filter",
    # segmentation (Horprasert); segment() itself stays in voxmocap.segment so that the
    # module name is not shadowed
    "BackgroundModel": ".segment",
    "Cleanup": ".segment",
    # labeling and acquisition (Sec. 6.2, 7)
    "Acquirer": ".acquisition",
    "BodyLengthNetwork": ".bayes",
    "label_voxels": ".labeling",
    # end to end
    "Config": ".config",
    "load_config": ".config",
    "FrameResult": ".tracker",
    "Tracker": ".tracker",
}

__all__ = ["__version__", "get_num_threads", "set_num_threads", *_LAZY]


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'voxmocap' has no attribute {name!r}")
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
