"""The pipeline: which stages a scene needs, run over its frames, tables out.

``foldvision analyze SCENE --out DIR`` is :func:`run_scene`. It reads the Scene once and
unpacks it into explicit arguments (kernels never see it), builds a :class:`Plan` from the
scene's kind and ``[outputs] want`` (:func:`plan_scene`; a stage no requested output needs
does not run), runs the kind's per-frame kernel over every frame in order (in one process
or ``jobs`` processes), calibrates pixels to millimetres, and writes into ``DIR``:

- ``measurements.csv``: one row per input frame, ``frame, file, status, message`` first;
  every other column carries its unit (names from :mod:`foldvision.columns`);
- ``centerlines.csv``: long format ``frame, s_mm, x_mm, y_mm, theta, kappa_per_mm``;
- ``overlays/``: QA pictures of a few frames (:mod:`foldvision.qa`);
- ``summary.json``: scene-level results, the Scene as read, the plan, frame counts by
  status, versions; written last, it marks the run complete (:mod:`.outdir`).

Modules: :mod:`.plan` (the plan and the kernel registry), :mod:`.loop` (the frame loop and
its workers), :mod:`.fold` (calibration and the sweep's last stable frame), :mod:`.outdir`
(staged, atomic outputs), :mod:`.run` (the stages in order).
"""
from .fold import LAST_STABLE_RULE, Calibration, calibrate, last_stable, scale_by_l_eg
from .loop import FrameRecord, FrameSource, measure_frames, measure_one
from .outdir import MARKER, OUTPUT_NAMES, OutputFolder
from .plan import (KERNEL_SPECS, KERNELS, PENDING_KINDS, Plan, Stage, UnsupportedKindError,
                   plan_scene, resolve_kernel)
from .run import RunResult, read_frames, run_scene

__all__ = [
    "run_scene", "RunResult", "plan_scene", "Plan", "Stage", "UnsupportedKindError",
    "resolve_kernel", "KERNELS", "KERNEL_SPECS", "PENDING_KINDS", "read_frames",
    "measure_frames", "measure_one", "FrameRecord", "FrameSource", "Calibration", "calibrate",
    "scale_by_l_eg", "last_stable", "LAST_STABLE_RULE", "OutputFolder", "OUTPUT_NAMES",
    "MARKER",
]
