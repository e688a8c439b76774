"""l_eg from the fold shapes of scenes whose scene.toml already gives it: a check, not a scale.

analyze runs the whole-shape l_eg fit (:mod:`foldvision.fit.shape_l_eg`) only when l_eg is
not given, to spare every fold scene some 20 theory solves per frame. A report is where a
physicist wants the material's l_eg held against what the shapes say, so for a fold scene
with a given (or material) l_eg the report runs the same stage on the analysis' own tables
(measurements.csv, centerlines.csv), with the sheet's stated thickness as the end height
where the scene gives it (see :func:`shape_check`). The scene is still scaled by the given l_eg: the shape
value is only compared with it.

The result is kept in ``OUT/scenes/<name>/l_eg_shape_check.json`` under a key made of the
two tables' sha256 and the foldvision version, so a re-run that reuses the analysis reuses
the check (a few CPU seconds per sweep), and a new analysis makes a new one.
"""
from __future__ import annotations

import hashlib
import json
import logging

import pandas as pd

from .. import __version__
from ..fit.l_eg import LEgEstimate, measured_l_eg
from ..io import write_json_atomic
from .gather import AnalyzedScene

log = logging.getLogger(__name__)

CACHE = "l_eg_shape_check.json"
TABLES = ("measurements.csv", "centerlines.csv")


def _stated_thickness_m(s: AnalyzedScene) -> float | None:
    h = ((s.summary.get("scene") or {}).get("sheet") or {}).get("thickness_m")
    return float(h) if isinstance(h, (int, float)) and h > 0 else None


def _key(s: AnalyzedScene) -> str | None:
    h = hashlib.sha256(f"{__version__} end height {_stated_thickness_m(s)!r}".encode())
    for name in TABLES:
        try:
            h.update((s.out / name).read_bytes())
        except OSError:
            return None
    return h.hexdigest()


def needs_check(s: AnalyzedScene, source: str) -> bool:
    """A fold scene scaled by a given l_eg whose analysis did not fit l_eg to its shapes."""
    fit = (s.summary.get("results") or {}).get("l_eg_fit")
    ran = isinstance(fit, dict) and fit.get("status") not in (None, "not_available")
    return s.ok and s.kind == "fold" and source in ("given", "material") and not ran


def shape_check(s: AnalyzedScene) -> LEgEstimate | None:
    """The fold-shape l_eg of scene ``s`` from its analysis tables (cached), or None."""
    key = _key(s)
    if key is None:
        return None
    cache = s.out / CACHE
    try:
        stored = json.loads(cache.read_text())
        if stored.get("key") == key:
            return measured_l_eg({"results": {"l_eg_fit": stored["l_eg_fit"]}}, s.name)
    except (OSError, ValueError, KeyError, TypeError):
        pass
    from ..pipeline.shape_fit import fit_l_eg_stage

    mm_per_px = ((s.summary.get("results") or {}).get("calibration") or {}).get("mm_per_px") \
        or ((s.summary.get("scene") or {}).get("camera") or {}).get("mm_per_px")
    if not mm_per_px:
        return None
    try:
        table = pd.read_csv(s.out / TABLES[0])
        centerlines = pd.read_csv(s.out / TABLES[1])
    except (OSError, ValueError) as exc:
        log.warning("%s: no shape check of l_eg: %s", s.name, exc)
        return None
    # The end rests one *physical* thickness above the lower layer. The table's
    # thickness_mm is the drawn line's optical width (0.8-2.4 px on the samples: 5 to 9
    # times a PET shim's thickness), which raised the end by that much and biased l_eg low
    # by 0.1-0.4% there, outside the fit's interval. Where the scene states the sheet's
    # thickness, that is the end height; the optical width only stands in without it.
    h = _stated_thickness_m(s)
    if h is not None:
        table = table.assign(thickness_mm=h * 1e3)
    log.info("%s: fitting l_eg to the fold shapes (a check of the given l_eg)", s.name)
    _, fit = fit_l_eg_stage(table, centerlines, mm_per_px=float(mm_per_px))
    write_json_atomic(cache, {"key": key, "l_eg_fit": fit})
    return measured_l_eg({"results": {"l_eg_fit": fit}}, s.name)
