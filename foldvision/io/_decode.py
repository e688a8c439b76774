"""Bytes of one image file -> the array as stored, or a status saying why not.

OpenCV is a good decoder and a poor witness: depending on the build, a truncated PNG or
JPEG comes back as ``None`` (OpenCV 5 here) or as a complete-looking array whose lower part
is grey (libjpeg's "premature end of data" is only a warning in OpenCV 4.x). So the file's
structure is checked first, from its bytes, for the formats :func:`open_frames` reads by
default; the decoder is only asked once the file looks complete.

The checks are cheap (chunk headers, a marker search, the TIFF directory), not a validation:
a file that passes them and still fails to decode is a ``decode_error``.
"""
from __future__ import annotations

import struct

import cv2
import numpy as np

#: leading bytes (magic numbers) of the formats read by default, and their names
_SIGNATURES = (
    (b"\x89PNG\r\n\x1a\n", "PNG"),
    (b"\xff\xd8\xff", "JPEG"),
    (b"II*\x00", "TIFF"),
    (b"MM\x00*", "TIFF"),
    (b"II+\x00", "BigTIFF"),
    (b"MM\x00+", "BigTIFF"),
    (b"BM", "BMP"),
)


def sniff_format(data: bytes) -> str | None:
    """Name of the image format ``data`` starts with, or None if it is none of ours."""
    for magic, name in _SIGNATURES:
        if data.startswith(magic):
            return name
    return None


def _png_problem(data: bytes) -> str | None:
    # Walk the chunk headers (length, type, data, CRC) up to IEND. A file cut anywhere ends
    # inside a chunk or before IEND; looking only at the last 12 bytes would also accept a
    # file that merely has trailing junk, but would miss nothing else.
    pos, n = 8, len(data)
    while pos + 8 <= n:
        length = int.from_bytes(data[pos:pos + 4], "big")
        kind = data[pos + 4:pos + 8]
        end = pos + 12 + length
        if end > n:
            name = kind.decode("latin-1") if kind.isalpha() else "a"
            return (f"its {name} chunk needs {end - n} more bytes than the file holds "
                    f"({n} bytes)")
        if kind == b"IEND":
            return None
        pos = end
    return f"it ends after {n} bytes without the IEND chunk that closes every PNG"


def _jpeg_problem(data: bytes) -> str | None:
    # Entropy-coded data stuffs every 0xFF as FF 00, so FF D9 (end of image) cannot occur by
    # chance after the last start-of-scan (FF DA). Searching after the last SOS rather than
    # demanding FF D9 as the final two bytes tolerates cameras that pad the file, and is not
    # fooled by the EOI of an EXIF thumbnail, which comes before the main image's scan.
    sos = data.rfind(b"\xff\xda")
    if sos < 0:
        return f"it ends after {len(data)} bytes, before any image data (no start-of-scan marker)"
    if data.find(b"\xff\xd9", sos + 2) < 0:
        return (f"it ends after {len(data)} bytes without the end-of-image marker FF D9 "
                f"that closes every JPEG")
    return None


def _tiff_values(data: bytes, order: str, entry: tuple[int, int, bytes]) -> np.ndarray | None:
    typ, count, raw = entry
    dtype = {3: order + "u2", 4: order + "u4"}.get(typ)   # SHORT or LONG, all TIFF allows here
    if dtype is None:
        return None
    nbytes = np.dtype(dtype).itemsize * count
    if nbytes <= 4:                       # small arrays are stored inside the entry itself
        return np.frombuffer(raw[:nbytes], dtype)
    offset = struct.unpack(order + "I", raw)[0]
    if offset + nbytes > len(data):
        return np.array([len(data) + 1])  # the table itself is cut off: report as past the end
    return np.frombuffer(data, dtype, count, offset)


def _tiff_problem(data: bytes) -> str | None:
    # The first image directory lists where each strip (or tile) of pixels lies; a file cut
    # short is missing the tail of the last one. Only the first page is checked (it is the
    # one OpenCV returns); a malformed directory is left for the decoder to reject.
    n = len(data)
    order = "<" if data[:2] == b"II" else ">"
    if n < 8:
        return f"it ends after {n} bytes, inside the TIFF header"
    ifd = struct.unpack(order + "I", data[4:8])[0]
    if ifd + 2 > n:
        return f"its image directory starts at byte {ifd} but the file has only {n} bytes"
    count = struct.unpack(order + "H", data[ifd:ifd + 2])[0]
    if ifd + 2 + 12 * count > n:
        return f"its image directory is cut off at byte {n}"
    entries = {}
    for k in range(count):
        at = ifd + 2 + 12 * k
        tag, typ, cnt, raw = struct.unpack(order + "HHI4s", data[at:at + 12])
        entries[tag] = (typ, cnt, raw)
    for offsets_tag, counts_tag in ((273, 279), (324, 325)):   # strips, then tiles
        if offsets_tag in entries and counts_tag in entries:
            offsets = _tiff_values(data, order, entries[offsets_tag])
            sizes = _tiff_values(data, order, entries[counts_tag])
            if offsets is None or sizes is None or len(offsets) != len(sizes):
                return None
            needed = int((offsets.astype(np.int64) + sizes.astype(np.int64)).max())
            if needed > n:
                return f"its pixel data runs to byte {needed} but the file has only {n} bytes"
    return None


def _bmp_problem(data: bytes) -> str | None:
    n = len(data)
    if n < 14:
        return f"it ends after {n} bytes, inside the BMP header"
    size = int.from_bytes(data[2:6], "little")   # some writers leave 0 here: then no check
    if size and n < size:
        return f"its header promises {size} bytes but the file has only {n}"
    return None


_CHECKS = {"PNG": _png_problem, "JPEG": _jpeg_problem, "TIFF": _tiff_problem, "BMP": _bmp_problem}


def _as_stored(raw: np.ndarray) -> np.ndarray | None:
    """OpenCV's array -> grey HxW or RGB HxWx3 in the stored dtype; alpha dropped."""
    if raw.ndim == 2:
        return raw
    channels = raw.shape[2]
    if channels == 1:
        return raw[..., 0]
    if channels == 2:                     # grey + alpha
        return np.ascontiguousarray(raw[..., 0])
    if channels == 3:
        return cv2.cvtColor(raw, cv2.COLOR_BGR2RGB)
    if channels == 4:
        return cv2.cvtColor(raw, cv2.COLOR_BGRA2RGB)
    return None


def decode_image(data: bytes) -> tuple[np.ndarray | None, str, str]:
    """Decode one image file's bytes.

    Returns
    -------
    image : ndarray or None
        The array as stored (uint8/uint16/float, grey HxW or RGB HxWx3), None unless ok.
    status : str
        ``"ok"``, ``"empty_file"``, ``"truncated"``, ``"not_an_image"`` or ``"decode_error"``.
    detail : str
        What is wrong, as a clause to follow the file's name ("" when ok).
    """
    if not data:
        return None, "empty_file", "is an empty file (0 bytes)"
    fmt = sniff_format(data)
    if fmt in _CHECKS:
        try:
            problem = _CHECKS[fmt](data)
        except (struct.error, ValueError, IndexError):
            problem = None                # malformed rather than short: the decoder decides
        if problem:
            return None, "truncated", f"is a truncated {fmt} file: {problem}"
    try:
        raw = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    except cv2.error as exc:
        raw, why = None, str(exc).strip().splitlines()[-1]
    else:
        why = ""
    if raw is None:
        if fmt is None:
            return None, "not_an_image", (f"is not an image: its first bytes {data[:8]!r} "
                                          f"match no image format OpenCV reads")
        return None, "decode_error", (f"starts like a {fmt} file but OpenCV could not decode "
                                      f"it{': ' + why if why else ''} (the file may be corrupt)")
    image = _as_stored(raw)
    if image is None:
        return None, "decode_error", f"decoded to an unexpected shape {raw.shape}"
    return image, "ok", ""
