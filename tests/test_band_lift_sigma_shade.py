"""A band lift-off read at one level under a shadow's penumbra: the crossings move with the
light's change along the edge, and the contact's stated sigma must carry that shift; in
even light it must add (almost) nothing."""
import numpy as np
from scipy.special import ndtr

from foldvision.band_onset import band_liftoff
from foldvision.centerline import trace_loop
from foldvision.io import to_gray_float
from foldvision.segment import find_table
from foldvision.synth.fold_scenes import fold_for_gap, render_fold_frame
from foldvision.synth.imaging import Imaging

MPP, L_EG = 0.2, 37.1


def _fold(t_px, gap, depth, centre_dx, polarity="bright", seed=5):
    """A rendered fold (noise 2%, blur 1 px) times a soft shadow's edge (light falling by
    ``depth`` over ~80 px along x, centred ``centre_dx`` px from the lift-off), as the
    stress renderer's shadow multiplies the frame."""
    im = Imaging(size=(640, 1000), mm_per_px=MPP, thickness_px=t_px, polarity=polarity, tilt_deg=1.0,
                 noise_pct=2.0, psf_sigma_px=1.0, background=0.55 if polarity == "bright" else 0.78,
                 contrast=0.4, fibres=0, dust=0)
    img, row, _ = render_fold_frame(fold_for_gap(gap, t_px * MPP / L_EG), L_EG, im, thickness_mm=t_px * MPP,
                                    rng=seed)
    g = to_gray_float(img)
    x = np.arange(g.shape[1], dtype=float)
    g = g * (1.0 - depth * ndtr((x - (row["liftoff_x_px"] + centre_dx)) / 25.0))[None, :].astype(g.dtype)
    return g, row


def _liftoff(g):
    table = find_table(g)[0]
    trace, msg = trace_loop(g, table)
    assert trace is not None, msg
    u = table.along(trace.xy)
    xy = trace.xy
    ext = (u.min(), u.max())
    if min(abs(u[-1] - e) for e in ext) > min(abs(u[0] - e) for e in ext):
        xy, u = xy[::-1], u[::-1]
    on, lift_table = band_liftoff(g, table, xy, 1 if u[0] > u[-1] else -1, float(table.height(trace.xy).max()))
    assert on.success, on.message
    return on, lift_table


def test_lift_off_under_a_penumbra_lands_within_two_stated_sigma():
    # (the penumbra over the flat layer a few tens of px past the contact: the crossings
    # there sink with the light, the one level read at the trace does not)
    for t_px, dx in ((12.0, 30.0), (20.0, 60.0)):
        g, row = _fold(t_px, 1.6, 0.2, dx)
        on, lift_table = _liftoff(g)
        err = on.u0 - lift_table.along(np.array([row["liftoff_x_px"], row["liftoff_y_px"]]))
        assert abs(err) <= 2.0 * on.u0_err, (t_px, dx, err, on.u0_err)


def test_even_light_adds_little_to_the_lift_off_sigma():
    g, row = _fold(20.0, 1.6, 0.0, 0.0)
    on, lift_table = _liftoff(g)
    shaded, _ = _liftoff(_fold(20.0, 1.6, 0.2, 60.0)[0])
    # the same frame in even light states a fraction of the shaded frame's sigma: the
    # level term is the shadow's, not a blanket inflation
    assert on.u0_err < 0.25 * shaded.u0_err
    err = on.u0 - lift_table.along(np.array([row["liftoff_x_px"], row["liftoff_y_px"]]))
    assert abs(err) <= 2.0 * on.u0_err
