"""Any stored frame -> one float32 grey image in [0, 1], the form the image stages take."""
from __future__ import annotations

import numpy as np

#: ITU-R BT.709 luminance weights for (R, G, B): the primaries of sRGB and of most camera
#: colour pipelines. (OpenCV's cvtColor uses the older BT.601 weights, 0.299/0.587/0.114.)
LUMA_WEIGHTS = np.array([0.2126, 0.7152, 0.0722], dtype=np.float32)

# dividing (not multiplying by 1/255) rounds correctly: 51 -> 0.2f exactly, 255 -> 1.0
_FULL_SCALE = {np.dtype(np.uint8): 255.0, np.dtype(np.uint16): 65535.0, np.dtype(bool): 1.0}
# float frames within this of [0, 1] are clipped (rounding); further out is an error
_FLOAT_SLACK = 1e-6


def to_gray_float(image) -> np.ndarray:
    """Grey float32 image in [0, 1] from a uint8, uint16, bool or float frame, grey or RGB.

    Parameters
    ----------
    image : array_like
        Grey (H, W) or (H, W, 1), or colour (H, W, 3) in RGB order. Integers are scaled by
        their type's full range (so 12-bit data in uint16 spans [0, 0.0625]: contrast, not
        absolute level, is what the stages use); floats must already lie in [0, 1].

    Returns
    -------
    ndarray of float32, shape (H, W)
        A new array; the input is never modified or shared.

    Raises
    ------
    ValueError
        For an empty array, any other shape (a stack of frames, RGBA), any other dtype, or a
        float image with NaN or values outside [0, 1]; the message says what came and the fix.

    Examples
    --------
    >>> import numpy as np
    >>> to_gray_float(np.array([[0, 51, 255]], dtype=np.uint8))
    array([[0. , 0.2, 1. ]], dtype=float32)
    >>> to_gray_float(np.zeros((2, 3, 3), np.uint16)).shape
    (2, 3)
    """
    arr = np.asarray(image)
    expected = "expected a grey (H, W) or colour (H, W, 3) RGB image"
    if arr.size == 0:
        raise ValueError(f"image is empty (shape {arr.shape}); {expected}")
    if arr.ndim == 3 and arr.shape[2] == 1:
        arr = arr[..., 0]
    if not (arr.ndim == 2 or (arr.ndim == 3 and arr.shape[2] == 3)):
        hint = ""
        if arr.ndim == 3 and arr.shape[2] == 4:
            hint = "; drop the alpha channel first: image[..., :3]"
        elif arr.ndim == 3 and arr.shape[0] == 3:
            hint = "; channels come last: np.moveaxis(image, 0, -1)"
        elif arr.ndim > 3:
            hint = "; a stack of frames? convert one frame at a time"
        raise ValueError(f"image has shape {arr.shape}; {expected}{hint}")
    if arr.dtype in _FULL_SCALE:
        out = arr.astype(np.float32)
        scale = _FULL_SCALE[arr.dtype]
    elif np.issubdtype(arr.dtype, np.floating):
        out = arr.astype(np.float32)      # always a copy, even from float32
        scale = None
        lo, hi = float(np.min(out)), float(np.max(out))
        if not (np.isfinite(lo) and np.isfinite(hi)):
            raise ValueError("image holds NaN or infinite values; expected finite values in [0, 1]")
        if lo < -_FLOAT_SLACK or hi > 1.0 + _FLOAT_SLACK:
            raise ValueError(f"float image spans [{lo:g}, {hi:g}]; expected values in [0, 1] "
                             f"(divide by the sensor's full scale first)")
    else:
        raise ValueError(f"image has dtype {arr.dtype}; expected uint8, uint16, bool or float "
                         f"in [0, 1]")
    if out.ndim == 3:
        out = out @ LUMA_WEIGHTS          # (H, W, 3) @ (3,) -> (H, W), stays float32
    if scale is not None and scale != 1.0:
        out /= np.float32(scale)
    # rounding in the weighted sum can leave 1 + 1 ulp; the contract is [0, 1]
    return np.clip(out, 0.0, 1.0, out=out)
