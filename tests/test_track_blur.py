"""The full-frame search under heavy motion blur, on frames rendered with exact truth.

At 250 fps with a half-interval shutter the tip of a 15 mm sheet moves 8 px during one
exposure near the top of its sweep, across the sheet: its end is a faint swept band. A
search without a prediction (the first frame, a lost track) must still find the end there,
and where the signal cannot show the end it must say so rather than report a wrong one.
"""
import numpy as np
import pytest

from foldvision.synth.imaging import Imaging
from foldvision.synth.motion import PrescribedUnfolding
from foldvision.synth.options import Curve
from foldvision.synth.render import render_frame
from foldvision.synth.unfold_scenes import UnfoldFrames
from foldvision.kernels import Table
from foldvision.track import MEASURED, find_unfold_table, locate_tip

L_EG_MM, FPS = 15.0, 250.0
IMAGING = Imaging(size=(240, 400), mm_per_px=L_EG_MM / 55, noise_pct=1.0, full_well=2e4,
                  baseline_frac=0.85, exposure=0.5)


@pytest.fixture(scope="module")
def smeared():
    motion = PrescribedUnfolding(L_EG_MM * 1e-3)
    frames = UnfoldFrames(motion, IMAGING, fps=FPS, thickness_mm=0.5, n_sub=10)
    # the top of the sweep (progress 0.55 to 0.85), where the tip moves fastest across the
    # sheet; and the sheet flat on the table, which shows the layer and the table clearly
    taus = np.linspace(0.6, 0.9, 6)
    out = [frames.render(float(tau * motion.duration), rng=np.random.default_rng(i))
           for i, tau in enumerate(taus)]
    rest = frames.render(1.2 * motion.duration, rng=np.random.default_rng(99))[0]
    table, why = find_unfold_table([rest])
    assert table is not None, why
    return out, table


def test_a_smeared_tip_is_found_without_a_prediction(smeared):
    out, table = smeared
    for img, truth, _ in out:
        smear = truth["tip_speed_m_s"] * 1e3 / IMAGING.mm_per_px / FPS * IMAGING.exposure
        assert smear > 6.5                        # the case this is about
        r = locate_tip(img, table)
        assert r.status == "ok" and r.search == "full", r.message
        e = np.hypot(r.xy[0] - truth["tip_x_px"], r.xy[1] - truth["tip_y_px"])
        # before the weak signal of the smeared end was followed, these ends came out
        # 11-35 px short, as "ok"
        assert e < 0.5, (truth["t_s"], smear, e)


def test_a_sheet_that_goes_on_past_the_end_found_is_not_measured():
    # a dark sheet whose last 40 px are smeared over 8 px across (the same mass per length
    # spread four times wider: an eighth of its contrast per pixel, too weak for the search
    # to follow): the fitted end is where the smear starts, and the signal goes on past it
    x = np.linspace(40.0, 230.0, 800)
    strong = np.c_[x, 150.0 - 0.25 * (x - 40.0)]
    xf = np.linspace(230.0, 270.0, 200)
    faint = np.c_[xf, 150.0 - 0.25 * (xf - 40.0)]
    table_row = 180.0
    flat = np.c_[np.linspace(0.0, 40.0, 200), np.full(200, table_row - 1.0)]
    link = np.c_[np.full(100, 40.0), np.linspace(table_row - 1.0, 150.0, 100)]
    bg = 0.8
    curves = [Curve(flat, thickness_px=2.0, intensity=0.3),
              Curve(link, thickness_px=2.0, intensity=0.3),
              Curve(strong, thickness_px=2.0, intensity=0.3),
              Curve(faint, thickness_px=8.0, intensity=bg - 0.5 / 8)]
    img = render_frame(curves, size=(200, 320), dtype=np.float32,
                       rng=np.random.default_rng(3))
    table = Table(table_row - 1.0, 0.0, 2.0, 0.8, -1, 0.5, levels=(bg, 0.3, np.nan),
                  layer_columns=(0.0, 40.0))
    r = locate_tip(img, table, liftoff_col=40.0)
    assert r.status == "tip_uncertain" and r.status not in MEASURED, r
    assert "goes on past" in r.message
    # the error covers the stretch it may be short by (the faint part is 40 px: a fixed
    # 10 px understated it)
    assert min(r.err) > 40.0 - 1.0, r.err
    e = np.hypot(r.xy[0] - 270.0, r.xy[1] - (150.0 - 0.25 * 230.0))
    assert e < min(r.err)
