"""handfit: the Lien & Huang (1998) model-based hand fitter and its synthetic stereo harness.

The hand model, the fitter, the tracker, the OSMesa renderer and the marker detector of the C++
library, with numpy arrays in and out (float64, millimetres and radians unless a name says
otherwise), and ``handfit.dataset.Dataset`` for the datasets ``handfit dataset`` writes.
docs/python.md is the reference.

    import numpy as np, handfit
    model = handfit.HandModel()
    markers = model.marker_sites(model.gesture("fist"))      # (7, 3) mm
    result = handfit.fit(markers, method="exact")
    print(result.status, np.degrees(result.pose[6:]))
"""

import os as _os
import threading as _threading

from ._handfit import (
    DOF_NAMES,
    KEYPOINT_NAMES,
    MARKER_NAMES,
    METHODS,
    REDUCED_NAMES,
    STATUS_NAMES,
    BatchFitResult,
    Calibration,
    Detection,
    Detector,
    Fitter,
    FitResult,
    HandCalibration,
    HandModel,
    HandShape,
    Kinematics,
    RenderedView,
    Renderer,
    SmoothedFit,
    StereoRender,
    Tracker,
    SHAPE_DIM_NAMES,
    __version__,
    calibrate_hand,
    default_scene,
    gesture_names,
    gl_available,
    load_rig,
    load_scene,
    read_depth_tiff,
    read_image,
    read_hand_side,
    read_mask_png,
    write_image,
)
from . import dataset

__all__ = [
    "DOF_NAMES", "KEYPOINT_NAMES", "MARKER_NAMES", "METHODS", "REDUCED_NAMES", "SHAPE_DIM_NAMES",
    "STATUS_NAMES", "BatchFitResult", "Calibration", "Detection", "Detector", "Fitter", "FitResult",
    "HandCalibration", "HandModel", "HandShape", "Kinematics", "RenderedView", "Renderer", "SmoothedFit",
    "StereoRender", "Tracker", "calibrate_hand", "dataset", "default_fitter", "default_renderer",
    "default_scene", "detect", "fit", "fit_batch", "gesture_names", "gl_available", "load_rig",
    "load_scene", "read_depth_tiff", "read_hand_side", "read_image", "read_mask_png", "render",
    "write_image",
]

# The module-level helpers share one Fitter (its solution functions are built once, a few ms) and
# one Renderer per process: an OSMesa context is not carried across fork(), so a child process
# makes its own.
_lock = _threading.Lock()
_fitter = None
_renderer = None
_renderer_pid = None


def default_fitter() -> Fitter:
    """The Fitter of the default hand model that fit() and fit_batch() use."""
    global _fitter
    with _lock:
        if _fitter is None:
            _fitter = Fitter()
        return _fitter


def default_renderer() -> Renderer:
    """The Renderer that render() uses (one per process)."""
    global _renderer, _renderer_pid
    with _lock:
        if _renderer is None or _renderer_pid != _os.getpid():
            _renderer = Renderer()
            _renderer_pid = _os.getpid()
        return _renderer


def fit(markers, **options) -> FitResult:
    """Fits the default hand model to a (7, 3) marker array (NaN row = missing): Fitter.fit."""
    return default_fitter().fit(markers, **options)


def fit_batch(markers, **options) -> BatchFitResult:
    """Fits (N, 7, 3) marker sets in several threads: Fitter.fit_batch."""
    return default_fitter().fit_batch(markers, **options)


def render(scene=None, **overrides) -> StereoRender:
    """Renders a scene as a stereo pair in this process: Renderer.render."""
    return default_renderer().render(scene, **overrides)


def detect(left, right, calibration, **options) -> Detection:
    """Detects and triangulates the seven markers of a stereo pair: Detector(calibration).detect."""
    return Detector(calibration, **options).detect(left, right)
