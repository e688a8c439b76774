"""A resting band's upper edge with a dip on its level stretch (a dark speck on the edge):
the edge is read on to the end's corner, and the touch-down lands on the renderer's truth
within its stated error (seed 0 study case 43 on the true table line: the edge tracker took
a 0.6 px dip for the start of a fibre, stopped 50 px short of the corner, and the end's
touch-down came from the columns 27 px late with 1.2 px stated)."""
import numpy as np
import pytest

from foldvision.io import to_gray_float
from foldvision.measure import measure_fold_frame
from foldvision.synth.fold_scenes import fold_for_gap, render_fold_frame
from foldvision.synth.imaging import Imaging

MPP, L_EG = 0.2, 37.1          # l_eg = 185.5 px, the bench's scale


def _render(t_px, polarity, tilt, gap, seed=5):
    bg = 0.55 if polarity == "bright" else 0.78
    im = Imaging(size=(640, 1000), mm_per_px=MPP, thickness_px=t_px, polarity=polarity, tilt_deg=tilt,
                 noise_pct=3.0, psf_sigma_px=1.0, background=bg, contrast=0.4, fibres=0, dust=0)
    img, row, cl = render_fold_frame(fold_for_gap(gap, t_px * MPP / L_EG), L_EG, im,
                                     thickness_mm=t_px * MPP, rng=seed)
    return to_gray_float(img), row, np.stack([cl["x_px"], cl["y_px"]], 1)


def _dip_on_resting_edge(g, row, t_px, depth_px=1.0):
    """Background painted over the resting stretch's upper edge, ``depth_px`` deep over 3
    columns a few pixels past the touch-down towards the tip (the edge's crossing there drops
    by about that), where case 43's dip lay: the tracker, dropping the columns back to it,
    kept neither the resting run nor the end face within reach."""
    f = 6.0 / (row["dead_length_mm"] / MPP)
    x = (1 - f) * row["touchdown_x_px"] + f * row["tip_x_px"]
    y = (1 - f) * row["touchdown_y_px"] + f * row["tip_y_px"]
    top = y - 0.5 * t_px                      # the upper edge (image y grows downwards)
    xs = slice(int(round(x)) - 1, int(round(x)) + 2)
    ys = slice(int(np.floor(top - 3)), int(np.floor(top + depth_px)) + 1)
    out = g.copy()
    out[ys, xs] = np.median(g[: 40, :])       # the background, from the frame's top rows
    return out


# (before the resumed tracking each of these ended on the columns' amplitude step, the
# dead length 5.5, 37 and 15 px long with 1.1-1.25 px stated)
@pytest.mark.parametrize("t_px, polarity, tilt, gap, depth", [
    (24.0, "bright", 0.7, 2.65, 1.5),
    (33.0, "dark", -2.0, 2.65, 1.0),
    (33.0, "bright", 0.7, 2.7, 1.0),
])
def test_a_dip_on_the_resting_edge_leaves_the_touchdown_on_the_truth(t_px, polarity, tilt, gap, depth):
    g, row, truth = _render(t_px, polarity, tilt, gap)
    assert row["dead_length_mm"] > 0.15 * L_EG          # the end rests past delta_+
    g = _dip_on_resting_edge(g, row, t_px, depth)
    r = measure_fold_frame(g, want={"b", "delta"})
    assert r.ok, r.message
    assert "end face" in r.contact_method               # the end from its edges, not the columns
    dead_true = row["dead_length_mm"] / MPP
    # the dead length (tip to touch-down along the table) within 3 of its stated sigmas
    assert abs(r.dead_length_px - dead_true) < 3 * r.touchdown_err + 0.1
    assert abs(r.b_px * MPP - row["b_mm"]) < 3 * r.b_err * MPP
