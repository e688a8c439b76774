"""Writes that are all or nothing: to a temporary file beside the target, then a rename.

A reader (a report gathering many scenes, a second analysis, a sync client) never sees a
half-written table, and a failure mid-write leaves the previous file as it was and no temp
file behind. The temporary file lives in the target's directory, because a rename is only
atomic within one file system, and is named ``.<name>.<random>.tmp``: hidden, and skipped by
:func:`~foldvision.io.open_frames` and by anything that ignores dot-files or ``*.tmp``.
"""
from __future__ import annotations

import dataclasses
import json
import math
import os
import secrets
from contextlib import contextmanager
from pathlib import Path, PurePath
from typing import Mapping

import cv2
import numpy as np
import pandas as pd

TEMP_SUFFIX = ".tmp"
_IMAGE_SUFFIXES = (".png", ".tif", ".tiff", ".bmp", ".jpg", ".jpeg")


def _create_temp(path: Path) -> tuple[int, Path]:
    # os.open with mode 0o666 lets the umask decide the permissions, as for a plain open();
    # tempfile.mkstemp would make every output private (0o600).
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
    for _ in range(100):
        tmp = path.with_name(f".{path.name}.{secrets.token_hex(4)}{TEMP_SUFFIX}")
        try:
            return os.open(tmp, flags, 0o666), tmp
        except FileExistsError:
            continue
    raise FileExistsError(f"could not create a temporary file beside {path}")


@contextmanager
def atomic_open(path, mode: str = "wb", **open_kwargs):
    """Open a temporary file beside ``path``; on a clean exit it replaces ``path``.

    On an exception inside the ``with`` block the temporary file is removed and ``path`` is
    left untouched.
    """
    path = Path(path)
    fd, tmp = _create_temp(path)
    try:
        with open(fd, mode, **open_kwargs) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())         # the data reach the disk before the name does
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def atomic_write_bytes(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns the path."""
    with atomic_open(path, "wb") as fh:
        fh.write(data)
    return Path(path)


def atomic_write_text(path, text: str, *, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically, newlines as given (no platform translation)."""
    with atomic_open(path, "w", encoding=encoding, newline="") as fh:
        fh.write(text)
    return Path(path)


def write_csv_atomic(path, dataframe: pd.DataFrame, **to_csv_kwargs) -> Path:
    """Write a DataFrame as UTF-8 CSV (no index column, ``\\n`` line ends) atomically."""
    if not isinstance(dataframe, pd.DataFrame):
        raise TypeError(f"write_csv_atomic takes a pandas DataFrame, got {type(dataframe).__name__}")
    to_csv_kwargs.setdefault("index", False)
    to_csv_kwargs.setdefault("lineterminator", "\n")
    with atomic_open(path, "w", encoding="utf-8", newline="") as fh:
        dataframe.to_csv(fh, **to_csv_kwargs)
    return Path(path)


def _json_key(key):
    if isinstance(key, np.generic):
        key = key.item()
    if isinstance(key, PurePath):
        return str(key)
    if key is None or isinstance(key, (str, int, float, bool)):
        return key                        # json turns these into strings itself
    raise TypeError(f"cannot write a {type(key).__name__} key {key!r} to JSON")


def to_jsonable(obj):
    """``obj`` with numpy scalars and arrays, paths, tuples and dataclasses made plain JSON.

    NaN and infinities become None (JSON has no such numbers; ``null`` reads back as missing).

    >>> to_jsonable({"h": np.float32(1.5), "xs": np.array([1.0, np.nan]), "n": np.int64(3)})
    {'h': 1.5, 'xs': [1.0, None], 'n': 3}
    """
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, int):
        return int(obj)
    if isinstance(obj, float):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return to_jsonable(obj.item())
    if isinstance(obj, Mapping):
        return {_json_key(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, PurePath):
        return str(obj)
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_jsonable(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    raise TypeError(f"cannot write {type(obj).__name__} {obj!r:.80} to JSON; convert it to "
                    f"numbers, strings, lists or dicts first")


def write_json_atomic(path, obj, *, indent: int | None = 2) -> Path:
    """Write ``obj`` as strict JSON (see :func:`to_jsonable`) atomically.

    The object is converted before the file is opened, so one that cannot be written leaves
    nothing behind.
    """
    text = json.dumps(to_jsonable(obj), indent=indent, allow_nan=False, ensure_ascii=False)
    return atomic_write_text(path, text + "\n")


def write_image_atomic(path, array) -> Path:
    """Write a uint8/uint16 grey or RGB(A) image atomically, in the format of the suffix (PNG).

    Colour is given in RGB order, as :func:`~foldvision.io.open_frames` returns it, and
    converted to OpenCV's BGR for encoding, so writing and reading back is the identity for
    the lossless formats (PNG, TIFF, BMP for uint8).
    """
    path = Path(path)
    arr = np.asarray(array)
    suffix = path.suffix.lower()
    if suffix not in _IMAGE_SUFFIXES:
        raise ValueError(f"{path}: cannot tell the image format from {suffix or 'no suffix'!r}; "
                         f"expected one of {' '.join(_IMAGE_SUFFIXES)} (QA images are .png)")
    if arr.dtype not in (np.uint8, np.uint16):
        raise ValueError(f"{path}: image has dtype {arr.dtype}; expected uint8 or uint16 (for a "
                         f"float image in [0, 1]: (image * 255).round().astype(np.uint8))")
    if arr.size == 0:
        raise ValueError(f"{path}: image is empty (shape {arr.shape})")
    if arr.ndim == 3 and arr.shape[2] == 1:
        arr = arr[..., 0]
    if arr.ndim == 3 and arr.shape[2] == 3:
        arr = cv2.cvtColor(np.ascontiguousarray(arr), cv2.COLOR_RGB2BGR)
    elif arr.ndim == 3 and arr.shape[2] == 4:
        arr = cv2.cvtColor(np.ascontiguousarray(arr), cv2.COLOR_RGBA2BGRA)
    elif arr.ndim != 2:
        raise ValueError(f"{path}: image has shape {arr.shape}; expected (H, W), (H, W, 3) RGB "
                         f"or (H, W, 4) RGBA")
    try:
        ok, encoded = cv2.imencode(suffix, np.ascontiguousarray(arr))
    except cv2.error as exc:
        ok, why = False, str(exc).strip().splitlines()[-1]
    else:
        why = "OpenCV returned no data"
    if not ok:
        raise ValueError(f"{path}: could not encode a {arr.dtype} image of shape {arr.shape} as "
                         f"{suffix}: {why}")
    return atomic_write_bytes(path, encoded.tobytes())
