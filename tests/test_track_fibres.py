"""The end of a sheet with loose fibres beside it: the lateral fit past a run of rows a
fibre spoils, and an honest error when a fibre sits at the end itself."""
from __future__ import annotations

import numpy as np
import pytest

from foldvision.kernels import Table
from foldvision.synth.options import Curve
from foldvision.synth.render import render_frame
from foldvision.track import locate_tip
from foldvision.track.profile import END_OFFSET_PX, _poly_at_zero, _typical_rows

END = np.array([160.0, 40.0])                 # the sheet's end, px
D = np.array([np.cos(-0.6), np.sin(-0.6)])    # its outward tangent
N = np.array([-D[1], D[0]])
TABLE = Table(130.0, 0.0, 4.0, 0.7, -1, 0.0)


def _frame(behind: float, angle: float, *, bend: float = 0.0, side: float = 1.0,
           length: float = 18.0) -> np.ndarray:
    """A straight 4 px sheet ending at END, and a 1 px fibre of the sheet's grey leaving its
    edge ``behind`` px before the end, ``angle`` rad off the edge's normal, turning by
    ``bend`` rad along its length (the renderer's distractor fibres, placed by hand)."""
    s = np.linspace(0.0, 120.0, 600)[:, None]
    sheet = END - (120.0 - s) * D
    k = np.linspace(0.0, 1.0, 200)[:, None]
    phi = np.arctan2(side * N[1], side * N[0]) + angle + bend * k
    fibre = END - behind * D + side * 1.5 * N + np.cumsum(
        np.hstack([np.cos(phi), np.sin(phi)]) * length / 200, axis=0)
    return render_frame([Curve(sheet, thickness_px=4.0, intensity=0.2),
                         Curve(fibre, thickness_px=1.0, intensity=0.2, cap="square")],
                        size=(140, 240), dtype=np.float32)


def _locate(img):
    return locate_tip(img, TABLE, guess=END - 1.5 * D + 0.7 * N, direction=D, radius=10.0)


@pytest.mark.parametrize("behind, angle, bend, side", [
    (10.0, -1.2, 1.2, -1.0),    # curls back over the strip on the other side
    (6.0, 0.0, 0.0, 1.0),       # straight out, either side
    (6.0, 0.0, 0.0, -1.0),
    (14.0, -1.0, 0.5, 1.0),     # leaves at a shallow angle, running back along the sheet
])
def test_a_fibre_leaving_the_sheet_behind_its_end_does_not_move_the_end(behind, angle, bend,
                                                                         side):
    # (before: 0.89, 0.17, 0.13 and 0.99 px off, with errors of 0.03-0.56 px stated)
    r = _locate(_frame(behind, angle, bend=bend, side=side))
    assert r.status == "ok"
    assert np.hypot(*(np.array(r.xy) - END)) < 0.1


@pytest.mark.parametrize("behind, angle", [(1.0, 0.6), (10.0, -0.9)])
def test_a_fibre_at_the_end_grows_the_stated_error_to_cover_the_miss(behind, angle):
    # a fibre leaving the end's corner, or crossing the strip just behind it toward the end:
    # the end's own rows lie off the band's line, the errors grow by that offset (before:
    # 1.44 and 1.57 px off with 0.3 and 0.1 px stated)
    r = _locate(_frame(behind, angle))
    assert r.status == "ok"
    miss, err = np.hypot(*(np.array(r.xy) - END)), np.hypot(*r.err)
    assert err > END_OFFSET_PX
    assert miss < 2.0 * err


def test_the_lateral_fit_past_a_run_of_spoiled_rows():
    # a quadratic centreline, 9 of 35 rows pulled 1.5 px aside by a fibre (as seen on the
    # bench's fibres clip): a least-squares start bends towards them, the trimmed one not
    x = np.arange(-20.0, -2.9, 0.5)
    y = -0.1 + 0.02 * x + 1e-3 * x ** 2 + 0.003 * np.random.default_rng(1).standard_normal(x.size)
    spoiled = y.copy()
    spoiled[12:21] -= 1.5 * np.sin(np.linspace(0.1, np.pi - 0.1, 9))
    value, slope, err, _ = _poly_at_zero(x, spoiled, np.ones(x.size), (0, 1, 2))
    assert abs(value + 0.1) < 0.01 and abs(slope - 0.02) < 0.003
    assert err < 0.01
    # clean rows (a smooth wiggle for noise, no row standing out): the plain weighted least
    # squares, bit for bit, as before the trimmed start
    y = -0.1 + 0.02 * x + 1e-3 * x ** 2 + 0.003 * np.sin(1.7 * x)
    w = np.linspace(1.0, 2.0, x.size)
    V = np.vander(x, 3, increasing=True)
    coef = np.linalg.lstsq(V * np.sqrt(w)[:, None], y * np.sqrt(w), rcond=None)[0]
    value, slope, _, _ = _poly_at_zero(x, y, w, (0, 1, 2))
    assert value == coef[0] and slope == coef[1]


def test_rows_holding_more_than_the_sheet_are_dropped_not_those_holding_less():
    mass = np.full(30, 3.55) + 0.01 * np.random.default_rng(2).standard_normal(30)
    mass[5:9] += 0.8           # a fibre in the strip
    mass[20:23] -= 0.8         # the layer's filter lowering the sheet
    keep = _typical_rows(mass, np.ones(30, bool))
    assert not keep[5:9].any() and keep[20:23].all() and keep.sum() == 26
    # more than half spoiled: the median is no longer the sheet's, nothing is dropped
    mass[:18] += 0.8
    assert _typical_rows(mass, np.ones(30, bool)).all()
