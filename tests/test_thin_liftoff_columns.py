"""The lift-off of thin, noisy sheets, rendered with their exact truth (foldvision.synth via
the study's renderer, on the renderer's own table line): heights below
liftoff.COLUMN_THETA read in columns, not off the trace, and a fibre or speck crossing
those columns never taken for the sheet.
"""
import numpy as np
from foldvision.bench.vision import WANT
from foldvision.bench.vision_study import _along_err, render_case
from foldvision.measure import measure_fold_frame


def _case(gap, seed, *, fibres, dust, thickness=0.6, noise=4.0):
    return {"thickness_px": thickness, "l_eg_px": 150.0, "gap": gap, "polarity": "dark" if seed % 2 else "bright",
            "tilt_deg": 2.0 - 0.7 * (seed % 5), "noise_pct": noise, "psf_px": 1.0, "fibres": fibres,
            "dust": dust, "contrast": 0.35, "seed": 7000 + seed}


def _liftoff_errors(cases):
    errs, sigmas = [], []
    for c in cases:
        f = render_case(c)
        assert f is not None
        r = measure_fold_frame(f["gray"], want=WANT, table=f["true_table"])
        assert r.ok, r.message
        t = f["truth"]
        errs.append(_along_err(r.liftoff_xy, t.liftoff_x_px, t.liftoff_y_px, t.table_slope))
        sigmas.append(r.liftoff_err)
    return np.array(errs), np.array(sigmas)


def test_thin_noisy_lift_offs_do_not_lean():
    # a 0.6 px sheet under a 1 px blur at 4% noise: its refined trace leans towards the
    # loop's inside by a few hundredths of a pixel near the table, which the cubic rise
    # turned into lift-offs ~0.2 px early; read in columns the lean is gone
    cases = [_case(g, k, fibres=0, dust=0) for k, g in enumerate(np.linspace(1.35, 2.35, 10))]
    e, sg = _liftoff_errors(cases)
    assert abs(e.mean()) < 0.1               # (trace's heights: -0.16 +- 0.08 px)
    assert np.all(np.abs(e) < 2 * sg)


def test_fibres_across_the_columns_are_not_the_sheet():
    # columns take the strongest band in their window: only those near the trace (or, before
    # it starts, below its first point) count, and the stated sigmas stay honest with three
    # fibres in every frame (one of these twelve, a fibre lying along the foot, is 4 sigma
    # off with the trace's heights too)
    cases = [_case(g, 10 * seed + k, fibres=3, dust=0) for seed in (1, 2, 3, 4)
             for k, g in enumerate((1.5, 2.0, 2.3))]
    e, sg = _liftoff_errors(cases)
    assert np.mean(np.abs(e) < 2 * sg) >= 0.85
