"""The lower layer of a sheet thinner than its blur: the joint fit's grey bound, the loop
read whole where the noise breaks its line, and find_table on thin-sheet renders (own
draws, not the study's) against the renderer's truth."""
import numpy as np
import pytest
from scipy.special import ndtr

from foldvision.bench import vision_study as vs
from foldvision.segment import find_table
from foldvision.sheet_above import sheet_above_table
from foldvision.substrate import fit_layer_line


def _profiles(t, s, B, S, T, *, bare_from=700.0, noise=0.0, seed=0):
    """Exact band-on-step profiles of a layer (centre line a + b (x - x_mid)), with the
    bare table (a plain step at the layer's bottom edge) past ``bare_from``."""
    rng = np.random.default_rng(seed)
    a, b = 100.3, 0.01
    cols = np.arange(64) * 16.0 + 8.0
    x_mid = 0.5 * (cols[0] + cols[-1])
    bare = cols > bare_from
    centre = a + b * (cols - x_mid)
    rows = np.round(centre)[:, None] + np.arange(-12, 13)[None, :]
    pt = ndtr((rows - (centre[:, None] - t / 2)) / s)
    pb = ndtr((rows - (centre[:, None] + t / 2)) / s)
    pt = np.where(bare[:, None], pb, pt)
    Y = B * (1 - pt) + S * (pt - pb) + T * pb + rng.normal(0, noise, rows.shape)
    return Y, rows, cols, x_mid, bare, a, b


@pytest.mark.parametrize("S", [0.30, 0.95])
def test_a_band_under_its_blur_leaves_the_thickness_floor_with_its_grey_bounded(S):
    # 0.5 px under 1.2 px of blur: t and S - B trade along a flat valley. Started at the
    # fit's 0.05 px floor with S held to the greys a pixel can hold, the fit must still
    # climb the valley: the band's cross-section t (S - B) is what the data fix
    t, s, B, T = 0.5, 1.2, 0.78 if S < 0.5 else 0.55, 0.42
    Y, rows, cols, x_mid, bare, a, b = _profiles(t, s, B, S, T)
    fit = fit_layer_line(Y, rows, cols, x_mid=x_mid, a0=a + 0.3, b0=b, t0=0.05, s0=s,
                         bare=bare, s_range=(0.0, 1.0))
    assert fit.success
    lay = fit.used & ~bare
    Bf, Sf, _ = np.median(fit.levels[lay], axis=0)
    assert 0.0 <= Sf <= 1.0
    assert fit.thickness * (Sf - Bf) == pytest.approx(t * (S - B), rel=0.05)
    # on exact profiles the minimum is the truth
    assert fit.thickness == pytest.approx(t, abs=0.05)
    assert fit.a == pytest.approx(a, abs=0.02)


def _case(t, polarity, psf, noise, *, seed, fibres=2, dust=1, tilt=3.0, l_eg=220.0, gap=1.8):
    return {"thickness_px": t, "l_eg_px": l_eg, "gap": gap, "polarity": polarity,
            "tilt_deg": tilt, "noise_pct": noise, "psf_px": psf, "fibres": fibres, "dust": dust,
            "contrast": 0.4, "seed": seed}


def test_a_thin_loop_broken_by_the_noise_is_read_whole():
    # a 0.53 px dark sheet under 1.2 px of blur at 4.8% noise (the vision study's seed 0
    # case 132, its draw written out): at half resolution its loop is a one-pixel line in
    # dozens of pieces, and its largest piece, part of the bulb, gives no side. Read whole,
    # it spans the free end's tip to past the lift-off (the bulb overhangs it), and its
    # tall end (the bulb) gives the side
    case = {"thickness_px": 0.5298865127644746, "l_eg_px": 238.3667449100848,
            "gap": 1.7155085721185341, "polarity": "dark", "tilt_deg": 3.4287841270394868,
            "noise_pct": 4.809674206730459, "psf_px": 1.2274520208179809, "fibres": 2,
            "dust": 1, "contrast": 0.3976436424209675, "seed": 477722748}
    f = vs.render_case(case)
    tr = f["truth"]
    x = np.arange(f["gray"].shape[1])
    sheet = sheet_above_table(f["gray"], tr.table_row_at_col0_px + tr.table_slope * x - 3)
    x0, x1 = sheet.loop_span
    assert x0 < tr.tip_x_px + 40 and x1 > tr.liftoff_x_px
    assert sheet.layer_side == (-1 if tr.tip_x_px < tr.liftoff_x_px else 1)


@pytest.mark.parametrize("t,polarity,psf,noise,seed", [
    (0.5, "dark", 1.3, 4.5, 11), (0.5, "bright", 1.3, 4.5, 12), (0.5, "dark", 0.6, 4.5, 13),
    (0.5, "bright", 0.6, 4.5, 14), (0.7, "dark", 1.3, 1.5, 15), (1.0, "bright", 1.3, 4.5, 16)])
def test_a_thin_sheets_line_at_the_liftoff(t, polarity, psf, noise, seed):
    # the lift-off's onset is cubic: a level error of a few tenths of a pixel moves it by
    # pixels. The line at the lift-off within 0.25 px, and the thickness neither collapsed
    # (the sub-blur trade run down to the fit's floor) nor read several times over
    f = vs.render_case(_case(t, polarity, psf, noise, seed=seed))
    tr = f["truth"]
    table, msg = find_table(f["gray"])
    assert table is not None, msg
    x = tr.liftoff_x_px
    off = table.row0 + table.slope * x - (tr.table_row_at_col0_px + tr.table_slope * x)
    assert abs(off) < 0.25
    assert 0.3 * t < table.thickness_px < 2.0 * t + 0.3
