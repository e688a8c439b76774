"""A band's edge read at the light next to each column (foldvision.band_edge.local_levels,
recross) under uneven light: exact synthetic edges under a multiplicative shade, and a
band's end (band_tip) under a soft shadow against the renderer's truth."""
import numpy as np
from scipy.special import ndtr

from foldvision.band_edge import local_levels, recross, track_upper_edge
from foldvision.kernels import Table

ROW0 = 300.0                      # the table line's row: height v = ROW0 - y
EDGE_V, H_HALF = 60.0, 10.0       # a 20 px band whose upper edge is level at 60 px


def _shaded_band(shade, sigma=1.0, band=0.9, background=0.4):
    """A flat 20 px band (bright) below EDGE_V on a background, blurred, times a light
    field ``shade(x)`` (a shadow's penumbra or a gradient multiplies band and background)."""
    y, x = np.mgrid[0:480, 0:640].astype(float)
    v = ROW0 - y
    inside = ndtr((EDGE_V - v) / sigma) * ndtr((v - (EDGE_V - 2 * H_HALF)) / sigma)
    return ((background + (band - background) * inside) * shade(x)).astype(np.float32)


def _table():
    return Table(row0=ROW0, slope=0.0, thickness_px=2 * H_HALF, blur_px=1.0, polarity=1, rms_px=0.05)


def _penumbra(x):
    # light falling from 1 to 0.8 over ~80 px (a soft shadow's edge) around x = 320
    return 1.0 - 0.2 * ndtr((x - 320.0) / 25.0)


def test_local_level_puts_a_shaded_edge_on_its_true_height_where_one_level_does_not():
    img, table = _shaded_band(_penumbra), _table()
    # one level, half-way between band and background in the light on the left
    level = 0.5 * (0.9 + 0.4)
    u, e = track_upper_edge(img, table, 120.0, EDGE_V, +1, level=level, flat_columns=10**6, max_columns=400,
                            towards_rise=True)
    assert u.size > 300
    err_one = np.abs(e - EDGE_V)
    # under the shadow the single level (above the shaded half level) reads the edge low:
    # ~2.5 blur sigmas times the level's error in units of the local contrast
    assert err_one.max() > 0.5
    lv = local_levels(img, table, u, e, H_HALF, 1.0)
    # the local level is the shaded half level, column by column (to the running median's
    # lag across the penumbra: within 1% of the contrast)
    true_lv = 0.5 * (0.9 + 0.4) * _penumbra(u)
    assert np.abs(lv - true_lv).max() < 0.01 * 0.5
    e2 = recross(img, table, u, e, lv)
    assert np.abs(e2 - EDGE_V).max() < 0.05


def test_local_level_of_an_evenly_lit_edge_is_the_global_one():
    img, table = _shaded_band(lambda x: np.ones_like(x)), _table()
    u, e = track_upper_edge(img, table, 120.0, EDGE_V, +1, level=0.65, flat_columns=10**6, max_columns=300,
                            towards_rise=True)
    lv = local_levels(img, table, u, e, H_HALF, 1.0)
    np.testing.assert_allclose(lv, 0.65, atol=1e-4)
    np.testing.assert_allclose(recross(img, table, u, e, lv), e, atol=0.01)


def test_recross_keeps_the_former_height_where_no_crossing_is_within_reach():
    img, table = _shaded_band(lambda x: np.ones_like(x)), _table()
    u = np.arange(100.0, 110.0)
    v = np.full(u.size, EDGE_V + 8.0)           # 8 px above the edge: background only
    np.testing.assert_array_equal(recross(img, table, u, v, np.full(u.size, 0.65)), v)


def test_band_end_under_a_shadow_edge_lands_within_its_sigma(shadowed_fold, loop_path):
    from foldvision.band_tip import band_tip
    from foldvision.segment import find_table
    for polarity, dx in (("bright", 0.0), ("bright", -30.0), ("dark", 0.0)):
        # (the shadow's edge across the end: centred dx px from the true tip)
        g, row = shadowed_fold(22.0, 1.6, 0.3, dx, at="tip_x_px", polarity=polarity, tilt=1.0)
        table = find_table(g)[0]
        xy, direction, _ = loop_path(g, table)
        tip_dir = -direction
        bt = band_tip(g, table, xy, tip_dir)
        assert bt.success, bt.message
        true_u = table.along(np.array([row["tip_x_px"], row["tip_y_px"]]))
        assert abs(bt.u_tip - true_u) < 3.0 * bt.u_err + 0.1, (polarity, dx, bt.u_tip - true_u, bt.u_err)
