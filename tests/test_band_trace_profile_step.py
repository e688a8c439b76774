"""A band's profiles sampled every 1 px (ridge.profile_step) read its centreline as the
0.5 px samples do: the centroid and the Gaussian-weighted centroid of a t px plateau
between blurred edges are exact for a symmetric profile at either spacing."""
import numpy as np
import pytest
from scipy.special import erf

from foldvision.ridge import COARSE_PROFILE_FROM_PX, profile_step, refine_along_normals


def _arc_band(t: float, blur: float, radius: float = 150.0, shape=(260, 400)):
    """A band ``t`` px thick along a circle (centre (200, 230)), its edges blurred by a
    Gaussian of ``blur`` px (exact: the difference of two error functions across it)."""
    yy, xx = np.mgrid[0: shape[0], 0: shape[1]].astype(float)
    r = np.hypot(xx - 200.0, yy - 230.0)
    s = np.sqrt(2.0) * blur
    img = 0.5 * (erf((r - radius + 0.5 * t) / s) - erf((r - radius - 0.5 * t) / s))
    return img.astype(np.float32), radius


@pytest.mark.parametrize("t, blur", [(8.0, 0.6), (20.0, 1.0), (38.0, 0.8)])
def test_a_bands_centre_is_read_at_either_spacing(t, blur):
    sig, radius = _arc_band(t, blur)
    # points on the upper arc, started 1.5 px off the band's middle (a skeleton's error)
    ang = np.linspace(np.radians(200), np.radians(340), 300)
    start = np.stack([200.0 + (radius + 1.5) * np.cos(ang), 230.0 + (radius + 1.5) * np.sin(ang)], 1)
    half = 0.5 * t + 3.0 * blur + 2.0
    rs = float(np.hypot(blur, t / np.sqrt(12.0)) + 0.5)
    out = {}
    for step in (0.5, 1.0):
        xy, mass = refine_along_normals(sig, start, half_width=half, window=int(max(7, 2 * t)),
                                        iterations=3, ridge_sigma=rs, step=step)
        err = np.hypot(xy[:, 0] - 200.0, xy[:, 1] - 230.0) - radius
        inner = slice(20, -20)                     # (the ends' normals lean: not compared)
        assert np.abs(err[inner]).max() < 0.03, (step, np.abs(err[inner]).max())
        assert np.all(mass > 0)
        out[step] = xy[inner]
    # the two spacings give the same line to a few thousandths of a pixel
    assert np.abs(out[0.5] - out[1.0]).max() < 0.02


def test_coarse_samples_lie_symmetrically_about_the_point():
    # a profile that does not fall to zero at the window's ends (a band's foot on the
    # layer): with samples placed symmetrically a symmetric one is not moved at all
    sig = np.ones((60, 60), np.float32)
    sig[:, 20:41] = 3.0                            # a 21 px plateau, columns 20-40
    xy = np.array([[30.0, y] for y in np.arange(10.0, 50.0)])
    moved, _ = refine_along_normals(sig, xy, half_width=13.3, window=9, iterations=1, step=1.0)
    assert np.allclose(moved, xy, atol=1e-6)


def test_the_spacing_follows_the_sheets_thickness():
    assert profile_step(0.5) == profile_step(COARSE_PROFILE_FROM_PX - 0.01) == 0.5
    assert profile_step(COARSE_PROFILE_FROM_PX) == profile_step(40.0) == 1.0
