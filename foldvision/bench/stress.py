"""The study's frames under footage nobody prepared for (``python -m foldvision.bench.stress``).

The seeded study (:mod:`foldvision.bench.vision_study`) varies the sheet and the camera but
films every frame under one lighting, at one size, losslessly, at contrast >= 0.25. Here
the study's own draws (same seed, same frames) are rendered again under ONE stress at a
time, beside the same draws unstressed:

- ``illumination``: a gradient of 0.3 (one half-diagonal from the centre) at a random angle
  and 0.3 vignetting (the study: 0.08 and 0.08, along +x);
- ``shadow``: a soft elliptical shadow of depth 0.2-0.4 (40 px edge) somewhere in the frame;
- ``jpeg``: the 8-bit frame through JPEG at quality 75 and back (cv2), then the same float
  conversion a file read gets (:func:`foldvision.io.to_gray_float`);
- ``low_contrast``: contrast 0.12-0.2 at the study's noise in % of the contrast;
- ``size_640``, ``size_2048``: 640 x 512 and 2048 x 1536 frames; l_eg in px scaled so the
  fold fits (x1.5 for the large frame; for the small one the study's 80-250 px is mapped
  linearly onto 80-125 px so it stays within the issue's l_eg >= 80 px), thickness as drawn.

Every frame gets a row with a status, an exception included (``status`` "exception", its
text in ``error``). Printed per stress: the statuses, the within-target counts, |error| p90
and 2-sigma coverage of H, b, delta, area (the study's :func:`summarise_study`), and the
kernel's CPU ms. A stress's random parameters come from their own generator (seed, case,
stress), so adding a stress never changes another's frames.
"""
from __future__ import annotations

import argparse
import os
import traceback
import zlib
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from ..io import to_gray_float
from ..io.atomic import write_csv_atomic
from ..synth.imaging import Imaging
from ..synth.options import Lighting
from .vision_study import MPP, TARGETS, draw_case, study_frame, summarise_study, true_table

STRESSES = ("none", "illumination", "shadow", "jpeg", "low_contrast", "size_640", "size_2048")
STUDY_SIZE = (1024, 1280)          # (height, width), as the study renders
JPEG_QUALITY = 75


@dataclass(frozen=True)
class _AngledImaging(Imaging):
    """Imaging whose illumination gradient points along ``gradient_angle_deg`` (Imaging
    itself always lights along +x)."""

    gradient_angle_deg: float = 0.0

    def options(self, table_row):
        opts = super().options(table_row)
        opts["lighting"] = Lighting(background=self.background, gradient=self.gradient,
                                    gradient_angle_deg=self.gradient_angle_deg,
                                    vignetting=self.vignetting)
        return opts


def _stress_rng(seed: int, case: int, stress: str) -> np.random.Generator:
    return np.random.default_rng([seed, case, zlib.crc32(stress.encode())])


def stressed_imaging(case: dict, stress: str, rng: np.random.Generator) -> tuple[dict, dict]:
    """The case's imaging keywords under ``stress`` and the stress's drawn parameters.

    Returns (Imaging keywords, parameters written to the row); l_eg may be rescaled
    (``l_eg_px`` in the parameters)."""
    kw = dict(size=STUDY_SIZE, mm_per_px=MPP, thickness_px=case["thickness_px"],
              polarity=case["polarity"], tilt_deg=case["tilt_deg"], noise_pct=case["noise_pct"],
              psf_sigma_px=case["psf_px"], fibres=case["fibres"], dust=case["dust"],
              contrast=case["contrast"],
              background=0.55 if case["polarity"] == "bright" else 0.78)
    par: dict = {"l_eg_px": case["l_eg_px"]}
    if stress == "illumination":
        par["gradient_angle_deg"] = float(rng.uniform(0.0, 360.0))
        kw.update(gradient=0.3, vignetting=0.3, gradient_angle_deg=par["gradient_angle_deg"])
    elif stress == "shadow":
        par["shadow_depth"] = float(rng.uniform(0.2, 0.4))
        kw.update(shadow_depth=par["shadow_depth"])
    elif stress == "low_contrast":
        # Noise's read_pct is in % of the contrast: the study's noise_pct keeps its ratio
        par["contrast"] = float(rng.uniform(0.12, 0.2))
        kw.update(contrast=par["contrast"])
    elif stress == "size_640":
        kw.update(size=(512, 640))
        par["l_eg_px"] = 80.0 + (case["l_eg_px"] - 80.0) * (125.0 - 80.0) / (250.0 - 80.0)
    elif stress == "size_2048":
        kw.update(size=(1536, 2048))
        par["l_eg_px"] = 1.5 * case["l_eg_px"]
    elif stress not in ("none", "jpeg"):
        raise ValueError(f"unknown stress {stress!r}; one of {STRESSES}")
    return kw, par


def jpeg_round_trip(img: np.ndarray, quality: int = JPEG_QUALITY) -> np.ndarray:
    """The 8-bit frame as a JPEG file of that quality would give it back (grey)."""
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise RuntimeError("cv2.imencode failed")
    return cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)


def render_stressed(case: dict, stress: str, rng: np.random.Generator):
    """(frame dict as :func:`study_frame` takes, or None when the theory has no fold / it
    does not fit; the stress's parameters)."""
    from ..synth.fold_scenes import fold_for_gap, render_fold_frame

    kw, par = stressed_imaging(case, stress, rng)
    im = _AngledImaging(**kw)
    t, l_mm = case["thickness_px"], par["l_eg_px"] * MPP
    try:
        sol = fold_for_gap(case["gap"], t * MPP / l_mm)
        img, row, cl = render_fold_frame(sol, l_mm, im, thickness_mm=t * MPP,
                                         rng=np.random.default_rng(case["seed"]))
    except (RuntimeError, ValueError):
        return None, par
    if stress == "jpeg":
        img = jpeg_round_trip(img)
    return {"scene": "stress", "frame": 0, "gray": to_gray_float(img), "truth": pd.Series(row),
            "centreline": np.stack([cl["x_px"], cl["y_px"]], 1), "mpp": MPP,
            "true_table": true_table(row, im)}, par


def measure_row(f: dict | None) -> dict:
    """study_frame's row; a frame that does not render or raises still gets a status."""
    if f is None:
        return {"status": "not_rendered"}
    try:
        return study_frame(f)
    except Exception as exc:          # noqa: BLE001 - the bench must give every frame a row
        return {"status": "exception", "error": f"{type(exc).__name__}: {exc}",
                "where": traceback.extract_tb(exc.__traceback__)[-1].name}


def study_cases(n: int, seed: int):
    """The study's first ``n`` draws (the study redraws a case with no fold in the theory)."""
    from .vision_study import render_case
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        case = draw_case(rng)
        if render_case(case) is not None:
            out.append(case)
    return out


def run_stress(out_dir, n: int, *, seed: int = 0, stresses=STRESSES) -> pd.DataFrame:
    cv2.setNumThreads(1)
    if os.environ.get("OMP_NUM_THREADS") != "1":
        print("note: OMP_NUM_THREADS is not 1; numpy's BLAS may use more than one core")
    from ..onset import prepare_tables
    prepare_tables()
    rows = []
    for k, case in enumerate(study_cases(n, seed)):
        for s in stresses:
            f, par = render_stressed(case, s, _stress_rng(seed, k, s))
            rows.append({"case": k, "stress": s, **case, **par, **measure_row(f)})
    df = pd.DataFrame(rows)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_csv_atomic(out / "stress_frames.csv", df, index=False)
    summary = summarise_stress(df)
    write_csv_atomic(out / "stress.csv", summary, index=False)
    print(f"stress: {n} study draws (seed {seed}), each under one stress at a time")
    with pd.option_context("display.width", 200, "display.max_columns", 40):
        print(summary.to_string(index=False, float_format=lambda v: f"{v:.3g}"))
    print(f"\nwithin: frames within the issue's target ({', '.join(f'{q} {v:g}%' for q, v in TARGETS.items())}"
          f" of l_eg, area of itself); p90: |error| p90; cov: fraction within 2 stated sigma; "
          f"ms: kernel CPU ms (ok frames) median/max. Wrote {out / 'stress.csv'} and {out / 'stress_frames.csv'}")
    return df


def summarise_stress(df: pd.DataFrame) -> pd.DataFrame:
    """One row per stress: statuses, then per quantity within-target / p90 / coverage."""
    rows = []
    for s, g in df.groupby("stress", sort=False):
        r = {"stress": s, "frames": len(g), "ok": int((g.status == "ok").sum()),
             "statuses": "; ".join(f"{k} {v}" for k, v in g.status.value_counts().items() if k != "ok")}
        sm = summarise_study(g).set_index("quantity")
        for q in TARGETS:
            r[f"{q}_within"] = int(sm.loc[q, "within_target"])
            r[f"{q}_p90"] = sm.loc[q, "p90"]
            r[f"{q}_cov"] = sm.loc[q, "within_2_sigma"]
        ok = g[g.status == "ok"]
        r["ms_median"] = ok.kernel_cpu_ms.median() if len(ok) else np.nan
        r["ms_max"] = ok.kernel_cpu_ms.max() if len(ok) else np.nan
        rows.append(r)
    return pd.DataFrame(rows)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=60)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", required=True)
    ap.add_argument("--stresses", default=",".join(STRESSES),
                    help="comma-separated subset of " + ",".join(STRESSES))
    a = ap.parse_args(argv)
    run_stress(a.out, a.n, seed=a.seed, stresses=tuple(a.stresses.split(",")))


if __name__ == "__main__":
    main()
