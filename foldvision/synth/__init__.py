"""Synthetic frames with exact ground truth: theory shapes and motions -> rendered frames.

- :mod:`.render`: :func:`render_frame` draws sheet centrelines (pixel polylines) seen
  edge-on, with table, lighting, blur, motion blur, noise and distractors;
  :func:`frame_truth` returns the exact image-coordinate geometry that is drawn.
- :mod:`.options`: the frozen option objects (:class:`Curve`, :class:`MovingCurve`,
  :class:`Lighting`, :class:`Table`, :class:`Camera`, :class:`Noise`, :class:`Distractors`).
- :mod:`.noise`: sensor noise and quantisation on their own, to re-noise a clean render.

Coordinates: x = column, y = row, origin at the centre of pixel (0, 0) (see :mod:`.render`).
"""
from .noise import add_noise, quantise
from .options import Camera, Curve, Distractors, Lighting, MovingCurve, Noise, Table
from .render import (CurveTruth, FrameTruth, SceneTransform, TableTruth, curve_coverage,
                     frame_truth, render_frame)

__all__ = [
    "Camera", "Curve", "CurveTruth", "Distractors", "FrameTruth", "Lighting", "MovingCurve",
    "Noise", "SceneTransform", "Table", "TableTruth", "add_noise", "curve_coverage",
    "frame_truth", "quantise", "render_frame",
]
