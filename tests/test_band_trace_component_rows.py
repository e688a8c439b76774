"""The loop's component is labelled on the rows above the cut only (loop_component.
_loop_component): its labels must be those of the whole image's weak mask, labelled whole,
whatever the parity of the last row kept (Grana's labelling works on 2 x 2 blocks), with
or without a height grid, on a band whose crop reaches far below the table line."""
import cv2
import numpy as np
import pytest

import foldvision.loop_component as LC
from foldvision.kernels import Table


def _band(h, row0, t=24.0, seed=0):
    """A dark band's arch standing on a table line at ``row0``, with noise and specks."""
    rng = np.random.default_rng(seed)
    w, cx, r = 420, 210.0, 120.0
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    arch = 0.3 * (np.abs(np.hypot(xx - cx, yy - row0) - r) < 0.5 * t) * (yy < row0 - t)
    gray = (0.7 - arch + rng.normal(0, 0.01, (h, w))).astype(np.float32)
    gray[rng.integers(0, h, 40), rng.integers(0, w, 40)] -= 0.2        # specks
    tab = Table(row0=row0, slope=0.013, thickness_px=t, blur_px=1.0, polarity=-1, rms_px=0.0,
                levels=(0.7, 0.4, 0.4), layer_columns=(0.0, float(w)))
    return gray, tab


@pytest.mark.parametrize("row0", [200.0, 200.5, 201.0, 201.5])
@pytest.mark.parametrize("with_grid", [False, True])
def test_labels_are_the_whole_images(row0, with_grid):
    gray, tab = _band(330, row0)
    sig, noise = LC.sheet_signal(gray, tab)
    height = LC._height_grid(tab, sig.shape)
    lab, k, box, floor = LC._loop_component(sig, noise, height if with_grid else None, tab,
                                            with_floor=True)
    cut = tab.thickness_px + 2.5 * tab.blur_px + 1.0
    # the premise: many rows of the image lie wholly below the cut
    assert not (height[-60:] > cut).any()
    whole = ((sig > floor) & (height > cut)).astype(np.uint8)
    n, expected = cv2.connectedComponents(whole, connectivity=8, ltype=cv2.CV_32S)
    assert lab.shape == sig.shape and lab.dtype == np.int32
    assert np.array_equal(lab, expected)
    x, y, w, h = box
    rows, cols = np.nonzero(expected == k)
    assert (x, y, w, h) == (cols.min(), rows.min(), cols.max() - cols.min() + 1, rows.max() - rows.min() + 1)
    # the arch (columns ~66-354) is the component picked
    assert x < 90 and x + w > 330
