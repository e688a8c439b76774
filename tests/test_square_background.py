"""The composed square opening/closing (wide background filters) against OpenCV's own."""
import cv2
import numpy as np
import pytest

from foldvision.square_background import COMPOSED_SQUARE_FROM, square_background


@pytest.mark.parametrize("k", [COMPOSED_SQUARE_FROM - 2, COMPOSED_SQUARE_FROM, 53, 77, 101])
@pytest.mark.parametrize("shape", [(157, 213), (40, 300), (30, 35)])   # last: smaller than k
@pytest.mark.parametrize("closing", [False, True])
def test_same_image_as_morphologyex(k, shape, closing):
    rng = np.random.default_rng(k + shape[0])
    img = rng.random(shape).astype(np.float32)
    img[shape[0] // 3, :] += 2.0          # a bright line and a dark spot near the border
    img[1, -2] -= 3.0
    kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (k, k))
    ref = cv2.morphologyEx(img, cv2.MORPH_CLOSE if closing else cv2.MORPH_OPEN, kernel)
    got = square_background(img, k, closing=closing)
    assert got.dtype == img.dtype and got.shape == img.shape
    np.testing.assert_array_equal(got, ref)
    # an opening lies under the image, a closing over it
    assert np.all(got >= img) if closing else np.all(got <= img)


def test_float64_and_a_line_narrower_than_the_square_is_removed():
    img = np.full((120, 140), 0.3)
    img[60:63, :] = 0.9                   # a 3 px bright sheet: gone from the opening
    got = square_background(img, 61, closing=False)
    np.testing.assert_array_equal(got, np.full_like(img, 0.3))
