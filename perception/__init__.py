"""Camera images to measurements and object poses (OpenCV).

:mod:`perception.camera`
    Pinhole camera math: :class:`CameraIntrinsics`, :class:`Pose`, :func:`look_at`,
    :func:`project` (numpy only).
:mod:`perception.recognition`
    Model-based recognition of a textured planar face (the printer's front):
    :class:`PlanarModel`, :class:`PlanarRecogniser`, :class:`Detection` (OpenCV SIFT).

The names are re-exported here lazily, so that importing :mod:`perception.camera` (which
``sim.camera`` does) does not import OpenCV.
"""
from __future__ import annotations

import importlib

_EXPORTS = {
    "CameraIntrinsics": "camera", "Pose": "camera", "Projection": "camera", "CameraGeometryError": "camera",
    "look_at": "camera", "project": "camera",
    "PlanarModel": "recognition", "PlanarRecogniser": "recognition", "Detection": "recognition",
    "TrainingViews": "recognition", "RecognitionModelError": "recognition",
    "RecognitionConfigError": "recognition", "RecognitionInputError": "recognition",
    "box_front_face": "recognition",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'perception' has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{module}"), name)
