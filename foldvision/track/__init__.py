"""Unfolding clips: the sheet's free end (its tip) in every frame, tracked from frame to frame.

Pixels and frames inside (x = column, y = row, origin at the centre of pixel (0, 0)); the
pipeline calibrates. Three layers, as trackpy's ``locate`` / ``batch``:

* :func:`locate_tip` - one frame, no memory: with a ``guess`` it searches a window around
  it (what a tracked frame costs: converting and filtering a window, not the frame), without
  one the whole frame;
* :class:`TipTracker` - the memory: predicts where the tip will be from the last frames
  (their real times, so dropped frames and jittery clocks are taken as they are), sizes the
  search window from the predicted step, checks the answer (the sheet's signal level, the
  jump from the prediction), and falls back to a full-frame search when the track is lost,
  saying so in the frame's status (``reacquired``);
* :func:`track_tip` - a sequence of frames in, a table with one row per frame out.

What "the tip" is: the end of the sheet opposite the lift-off, found as the farthest point
of the sheet along the sheet (a geodesic distance) from its foot; to sub-pixel precision
from the intensity profile, :mod:`.profile` (the half-level point of the signal
along the tangent, which for a motion-blurred end is its mid-exposure position). A tip
resting on the lower layer (before release) cannot be told from the layer and is
``tip_on_layer``; a tip lying on the table after impact is found along the table line
(``search = "flat"``), its height being that of the lower layer's centreline; a sheet that
runs out of the frame has ``tip_out_of_frame``.

A bouncing tip: once on the table, the end is kept on it unless the free fit finds it lifted
by a pixel or more at the same place along the table (then it is measured in the air, with a
larger error while its band still overlaps the layer's). A sheet running out of the frame's
edge is ``tip_out_of_frame``, unless a piece of it comes back into the frame (its far end is
then the tip); the first frame measured after frames out of the frame is ``reacquired``.

Statuses: ``ok`` and ``reacquired`` carry a measurement (:data:`MEASURED`); ``tip_on_layer``,
``tip_out_of_frame``, ``no_sheet``, ``duplicate_frame`` (pixels identical to the previous
frame: a camera that repeats frames) and the readers' own (``truncated``, ...) do not.

Modules: :mod:`.result` (what a frame gives), :mod:`.profile` (the end's intensity model and
its fit), :mod:`.window` (the fit on a window, in the air or on the table), :mod:`.search`
(:func:`locate_tip`), :mod:`.layer` (the clip's lower layer and lift-off), :mod:`.tracker`
(:class:`TipTracker`, :func:`track_tip`), :mod:`.clock` (the regular clock behind per-frame
timestamps, which the velocity is computed on).
"""
from .layer import default_liftoff, estimate_liftoff, find_unfold_table, free_side
from .result import ERR_FLOOR_PX, LEVEL_FACTOR, MEASURED, TipResult
from .search import locate_tip
from .tracker import TipTracker, track_tip

__all__ = ["locate_tip", "TipTracker", "track_tip", "TipResult", "MEASURED", "find_unfold_table",
           "estimate_liftoff", "free_side", "default_liftoff", "ERR_FLOOR_PX", "LEVEL_FACTOR"]
