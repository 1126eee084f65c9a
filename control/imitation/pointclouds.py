"""open3d, loaded so that it works on a machine without libusb, and point clouds handed to it from numpy arrays.

The ``open3d-cpu`` wheel links ``libusb-1.0`` for its RealSense support, a system library these
machines do not have; the ``libusb-package`` wheel ships one, which is loaded first (globally), so
open3d's own import finds it already there. Nothing of open3d's that needs a USB device is used.
"""

from __future__ import annotations

import ctypes
import functools
from types import ModuleType

import numpy as np


@functools.cache
def open3d() -> ModuleType:
    """The ``open3d`` module (imported on first use: it takes a second)."""
    try:
        import open3d as o3d
    except ImportError as first:
        if "libusb" not in str(first):
            raise
        import libusb_package

        ctypes.CDLL(str(libusb_package.get_library_path()), mode=ctypes.RTLD_GLOBAL)
        import open3d as o3d
    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)  # its warnings are for its own debugging
    return o3d


def cloud(points: np.ndarray, colors: np.ndarray | None = None):
    """An ``open3d.geometry.PointCloud`` of ``points`` (N, 3) metres, with ``colors`` (N, 3) in [0, 1]."""
    o3d = open3d()
    out = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, dtype=np.float64)))
    if colors is not None:
        out.colors = o3d.utility.Vector3dVector(np.asarray(colors, dtype=np.float64))
    return out
