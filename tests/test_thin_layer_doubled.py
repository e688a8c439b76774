"""A second sheet on a lower layer thinner than its blur (the free end's resting stretch):
its columns carry two sheets' cross-section signal and are left out of the table's joint
fit (foldvision.layer_signal), on exact profiles and on fold renders of my own draws."""
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.special import ndtr

from foldvision.bench import vision_study as vs
from foldvision.layer_signal import column_signal, doubled_columns, without_second_sheet
from foldvision.segment import find_table
from foldvision.substrate import fit_layer_line


def test_a_stretch_of_two_sheets_is_flagged_and_a_single_noisy_column_is_not():
    rng = np.random.default_rng(3)
    n = 60
    sig = 0.2 * (1 + 0.15 * rng.standard_normal(n))
    sig[30:42] *= 2.0                       # a resting end: two sheets on 12 columns
    sig[10] *= 2.2                          # a speck: one column
    cols = np.arange(n) * 8.0
    flagged = doubled_columns(sig, cols, np.ones(n, bool))
    assert flagged[30:42].sum() >= 11 and not flagged[:29].any() and not flagged[43:].any()


def test_nothing_is_dropped_where_most_of_the_layer_holds_two_sheets():
    # one sheet's signal is the median column's: a free end lying on most of the visible
    # layer leaves the fit as it was (no reference of one sheet to count against)
    sig = np.full(40, 0.4)
    sig[:10] = 0.2
    assert not doubled_columns(sig, np.arange(40) * 8.0, np.ones(40, bool)).any()


def _profiles(t, s, B, S, T, *, doubled, bare_from=900.0, noise=0.004, seed=0):
    """Exact band-on-step profiles of a layer (centre a + b (x - x_mid)), a second sheet
    lying on it in the columns ``doubled`` (two sheets touching: one band of 2 t of the
    same grey, its bottom edge the table's), the bare table past ``bare_from``."""
    rng = np.random.default_rng(seed)
    a, b = 100.3, 0.01
    cols = np.arange(72) * 16.0 + 8.0
    x_mid = 0.5 * (cols[0] + cols[-1])
    bare = cols > bare_from
    centre = a + b * (cols - x_mid)
    rows = np.round(centre)[:, None] + np.arange(-12, 13)[None, :]
    top = centre - t / 2 - np.where(doubled(cols), t, 0.0)
    pt = ndtr((rows - top[:, None]) / s)
    pb = ndtr((rows - (centre[:, None] + t / 2)) / s)
    pt = np.where(bare[:, None], pb, pt)
    Y = B * (1 - pt) + S * (pt - pb) + T * pb + rng.normal(0, noise, rows.shape)
    return Y, rows, cols, x_mid, bare, a, b


def test_the_column_signal_is_one_sheets_whatever_the_template_thickness():
    # under the blur only t (S - B) is fixed: a template at the fit's 0.05 px floor or at
    # three times the truth reads the same signal per column, one sheet's on the layer
    # alone and two sheets' under the resting end (the grey is left free for it)
    t, s, B, S, T = 0.5, 1.0, 0.78, 0.38, 0.42
    doubled = lambda c: (c > 300) & (c < 460)
    Y, rows, cols, x_mid, bare, a, b = _profiles(t, s, B, S, T, doubled=doubled, noise=0.0)
    for t_tpl in (0.05, 1.5):
        tpl = SimpleNamespace(a=a - 0.5 * (t_tpl - t), b=b, thickness=t_tpl, sigma=s)
        sig = column_signal(Y, rows, cols, x_mid, tpl, bare, -1)
        one = t * (B - S)
        lay = ~bare
        assert np.median(sig[lay & ~doubled(cols)]) == pytest.approx(one, rel=0.15)
        assert np.median(sig[lay & doubled(cols)]) == pytest.approx(2 * one, rel=0.15)


def test_the_joint_fit_without_the_resting_stretch_reads_the_layer_alone():
    # a 0.5 px bright sheet under 1 px of blur, its free end resting on 160 px of the layer:
    # fitted as one layer those columns make the band thicker and fainter and move the line
    # up by a share of that; dropped by their signal, the fit is the layer's alone
    t, s, B, S, T = 0.5, 1.0, 0.55, 0.95, 0.42
    Y, rows, cols, x_mid, bare, a, b = _profiles(t, s, B, S, T,
                                                 doubled=lambda c: (c > 300) & (c < 460))
    fit = fit_layer_line(Y, rows, cols, x_mid=x_mid, a0=a, b0=b, t0=1.0, s0=s, bare=bare,
                         s_range=(0.0, 1.0))
    assert fit.success
    sel = np.ones(len(cols), bool)
    f2, sel2 = without_second_sheet(Y, rows, cols, x_mid, fit, sel, bare, 1, t * (S - B),
                                    (0.0, 1.0), (0.0, 1.0))
    dropped = cols[~sel2]
    assert dropped.size and dropped.min() > 290 and dropped.max() < 470
    assert f2.thickness == pytest.approx(t, abs=0.1)
    assert f2.a == pytest.approx(a, abs=0.03)
    assert abs(f2.a - a) < abs(fit.a - a)


def _case(t, polarity, psf, noise, seed):
    # gap 2.6 l_eg: the free end comes down onto the layer and rests on it
    return {"thickness_px": t, "l_eg_px": 210.0, "gap": 2.6, "polarity": polarity,
            "tilt_deg": 3.0, "noise_pct": noise, "psf_px": psf, "fibres": 1, "dust": 1,
            "contrast": 0.4, "seed": seed}


@pytest.mark.parametrize("t,polarity,psf,noise,seed", [
    (0.5, "bright", 1.0, 4.0, 21), (0.5, "dark", 1.0, 4.0, 22), (0.6, "bright", 1.3, 3.0, 23),
    (0.6, "dark", 1.3, 3.0, 24), (0.8, "bright", 1.2, 4.5, 25), (0.8, "dark", 1.2, 4.5, 26)])
def test_a_thin_layer_under_a_resting_end_keeps_its_line_at_the_liftoff(t, polarity, psf, noise,
                                                                        seed):
    # the onset turns a level error into ~7 px of lift-off per px: the line at the
    # lift-off within 0.1 px with the resting end on the layer (before its columns were
    # dropped: 0.25, 0.21 and 0.12 px off on the second to fourth of these)
    f = vs.render_case(_case(t, polarity, psf, noise, seed))
    table, msg = find_table(f["gray"])
    assert table is not None, msg
    tr, tt = f["truth"], f["true_table"]
    x = float(tr.liftoff_x_px)
    off = (table.row0 + table.slope * x) - (tt.row0 + tt.slope * x)
    assert abs(off) < 0.1
    assert 0.2 * t < table.thickness_px < 1.5 * t + 0.3


def test_the_table_study_reports_the_thickness_read_by_true_thickness():
    import pandas as pd

    from foldvision.bench.table_study import thickness_by_bin
    ok = pd.DataFrame({"thickness_px": [0.5, 0.6, 1.5, 30.0],
                       "thickness_read_px": [1.0, 0.6, 1.5, 30.3],
                       "line_off_px": [0.2, -0.1, 0.0, 0.01]})
    lines = thickness_by_bin(ok)
    assert len(lines) == 3                      # no frame of 2-5 px: no line for it
    assert lines[0].startswith("  true t 0-1 px: 2 frames") and "median 1.50" in lines[0]
    assert "|line offset| p90 0.190 px" in lines[0]
    assert lines[2].startswith("  true t 5-inf px: 1 frames") and "median 1.01" in lines[2]
