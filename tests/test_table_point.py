"""Table.point is the inverse of Table.along and Table.height, on tilted lines too."""
import numpy as np

from foldvision.kernels import Table


def test_point_inverts_along_and_height():
    rng = np.random.default_rng(3)
    for slope in (0.0, 0.087, -0.05):
        t = Table(row0=512.3, slope=slope, thickness_px=2.0, blur_px=1.0, polarity=-1, rms_px=0.0)
        u, v = rng.uniform(-50, 1300, 20), rng.uniform(-5, 300, 20)
        xy = t.point(u, v)
        np.testing.assert_allclose(t.along(xy), u, atol=1e-9)
        np.testing.assert_allclose(t.height(xy), v, atol=1e-9)
