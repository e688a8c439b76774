"""Write a synthetic scene folder: scene.toml, frames, truth.csv, truth_centerlines.csv.

The folder is assembled under a temporary name beside the target and renamed into place
at the end, so an interrupted run never leaves a scene that looks complete.
"""
from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from ..scene import dump_scene_toml, load_scene


def frame_name(i: int, n: int, ext: str = "png") -> str:
    return f"frame_{i:0{max(4, len(str(n - 1)))}d}.{ext}"


def _encode(img: np.ndarray, ext: str) -> bytes:
    arr = img[..., ::-1] if img.ndim == 3 else img       # RGB -> BGR for OpenCV
    params = [cv2.IMWRITE_PNG_COMPRESSION, 9] if ext == "png" else []
    ok, buf = cv2.imencode(f".{ext}", arr, params)
    if not ok:
        raise RuntimeError(f"could not encode a {img.dtype} {img.shape} frame as {ext}")
    return buf.tobytes()


class SceneWriter:
    """Collects a scene's frames and truth, then commits the folder atomically.

    >>> import tempfile, numpy as np
    >>> with tempfile.TemporaryDirectory() as d:
    ...     w = SceneWriter(f"{d}/s", {"kind": "fold", "camera": {"mm_per_px": 0.1}})
    ...     name = w.add_frame(np.zeros((20, 30), np.uint8), {"H_mm": 1.0})
    ...     path = w.commit()
    ...     sorted(p.name for p in path.iterdir())
    ['frame_0000.png', 'scene.toml', 'truth.csv']
    """

    def __init__(self, folder, doc: dict, *, comment: str = "", ext: str = "png",
                 expected_frames: int = 10000):
        self.folder = Path(folder)
        self.doc = doc
        self.comment = comment
        self.ext = ext
        self.n_expected = expected_frames
        self.folder.parent.mkdir(parents=True, exist_ok=True)
        self._tmp = Path(tempfile.mkdtemp(dir=self.folder.parent, prefix=f".{self.folder.name}.", suffix=".tmp"))
        self.rows: list[dict] = []
        self.centrelines: list[pd.DataFrame] = []

    def add_frame(self, img: np.ndarray, truth: dict, centreline: dict | None = None) -> str:
        i = len(self.rows)
        name = frame_name(i, self.n_expected, self.ext)
        (self._tmp / name).write_bytes(_encode(img, self.ext))
        self.rows.append({"frame": i, "file": name, **{k: v for k, v in truth.items()
                                                       if k not in ("frame", "file")}})
        if centreline is not None:
            df = pd.DataFrame(centreline)
            df["frame"] = i
            self.centrelines.append(df)
        return name

    def add_file(self, name: str, data: bytes) -> None:
        (self._tmp / name).write_bytes(data)

    def commit(self) -> Path:
        try:
            (self._tmp / "scene.toml").write_text(dump_scene_toml(self.doc, self.comment))
            load_scene(self._tmp)                      # never write a scene we cannot read
            pd.DataFrame(self.rows).to_csv(self._tmp / "truth.csv", index=False,
                                           float_format="%.10g")
            if self.centrelines:
                pd.concat(self.centrelines, ignore_index=True).to_csv(
                    self._tmp / "truth_centerlines.csv", index=False, float_format="%.8g")
            if self.folder.exists():
                old = self.folder.with_name(f".{self.folder.name}.old")
                if old.exists():
                    shutil.rmtree(old)
                os.replace(self.folder, old)
                os.replace(self._tmp, self.folder)
                shutil.rmtree(old)
            else:
                os.replace(self._tmp, self.folder)
        except BaseException:
            self.abort()
            raise
        return self.folder

    def abort(self) -> None:
        shutil.rmtree(self._tmp, ignore_errors=True)
