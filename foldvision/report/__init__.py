"""Many scenes in, one report out: ``build_report(paths, out)`` (``foldvision report``).

- :mod:`.gather`: find scenes, fingerprints, (re)run analyze where results are stale.
- :mod:`.collect`: summaries and tables -> tidy tables in l_eg units, and the fits.
- :mod:`.compare`: every measured value beside its theory value or synthetic truth.
- :mod:`.figures`: the paper's figures 2c, 2d, 3c/d, 4b and the benchmark, with their data.
- :mod:`.sections`, :mod:`.html`: the self-contained report.html.
- :mod:`.build`: the whole run, staged and then moved into place.
"""
from .build import ReportResult, build_report
from .gather import AnalyzedScene, SceneRef, find_scenes, fingerprint, staleness

__all__ = ["AnalyzedScene", "ReportResult", "SceneRef", "build_report", "find_scenes",
           "fingerprint", "staleness"]
