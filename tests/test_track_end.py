"""The end's model on noisy frames: a free end's centreline (no moment, no shear at the end:
the curvature grows as the square of the distance from it) and the along profile weighted
by the band's expected signal."""
from __future__ import annotations

import numpy as np
from scipy.special import ndtr

from foldvision.kernels import Table
from foldvision.synth.options import Curve, Noise
from foldvision.synth.render import render_frame
from foldvision.track import locate_tip
from foldvision.track.profile import band_template

END = np.array([160.0, 40.0])
D = np.array([np.cos(-0.6), np.sin(-0.6)])
N = np.array([-D[1], D[0]])


def test_a_free_end_on_noisy_8bit_frames_to_a_twentieth_of_a_pixel_without_bias():
    # a 4 px sheet whose centreline leaves its end's tangent as 2e-6 s^4 (0.32 px at 20 px
    # back), 3% read noise and shot noise, 8 bits: 16 draws. The quadratic of before
    # followed no s^4 and summed the strip's edges with its core: tip RMS 0.102 px,
    # lateral bias 0.077 px (now 0.048 and 0.003)
    s = np.linspace(0.0, 120.0, 800)[::-1, None]
    line = END - s * D + 2e-6 * s ** 4 * N
    err = []
    for seed in range(16):
        img = render_frame([Curve(line, thickness_px=4.0, intensity=0.2)], size=(140, 240),
                           noise=Noise(full_well=2e4, read_pct=3.0), rng=seed)
        r = locate_tip(img, Table(130.0, 0.0, 4.0, 0.7, -1, 0.0), guess=END - 1.5 * D,
                       direction=D, radius=10.0)
        assert r.status == "ok"
        err.append(np.array(r.xy) - END)
    err = np.array(err)
    assert np.sqrt(np.mean(np.sum(err ** 2, axis=1))) < 0.07
    assert abs(np.mean(err @ N)) < 0.02 and abs(np.mean(err @ D)) < 0.03


def test_the_band_template_is_the_blurred_band():
    v = np.arange(-10.0, 10.01, 0.05)
    T = band_template(v, 4.0, 0.7, 0.0)
    # symmetric, peak 1, the blurred box's value at the band's edges, the whole band's
    # width under it
    assert np.allclose(T, T[::-1]) and abs(T.max() - 1.0) < 1e-12
    edge = (ndtr(4.0 / 0.7) - 0.5) / (ndtr(2.0 / 0.7) - ndtr(-2.0 / 0.7))
    assert abs(np.interp(2.0, v, T) - edge) < 1e-4
    assert abs(np.sum(T) * 0.05 * T.max() - 4.0 / (ndtr(2.0 / 0.7) - ndtr(-2.0 / 0.7))) < 1e-3
    # smeared by more than its thickness: as wide as the smear
    wide = band_template(v, 1.0, 0.7, 6.0)
    assert abs(np.sum(wide) * 0.05 - 6.0) < 0.05
