"""The output folder: a run's files appear together, or the run left no result behind.

Every file is first written (atomically) into a hidden staging folder inside ``DIR``,
``DIR/.partial-<pid>-<random>``. Only when all of them are there are they moved into
``DIR``, in this order:

1. the old ``summary.json`` is removed: from here on ``DIR`` holds no completed result;
2. the tables and overlays are renamed into place, and outputs of an earlier run that this
   run did not produce are removed (an old ``centerlines.csv`` must not pose as this run's);
3. ``summary.json`` is renamed into place last. It lists every file of the run with its
   size and SHA-256, so it is the completion marker: **a folder without summary.json, or
   whose files do not match its listing, holds no result.**

A run that fails or is interrupted before step 1 leaves ``DIR`` as it was (an earlier
complete result stays complete); one interrupted between steps 1 and 3 leaves no
summary.json. The staging folder is removed on any exception; one left by a killed process
is removed by the next run into the same ``DIR`` once that process is gone.
"""
from __future__ import annotations

import hashlib
import logging
import os
import re
import secrets
import shutil
from pathlib import Path

log = logging.getLogger(__name__)

MARKER = "summary.json"
#: everything a run may write into DIR (anything else there is left alone)
OUTPUT_NAMES = ("measurements.csv", "centerlines.csv", "chronophotograph.png", "folds.csv",
                "overlays", MARKER)
_STAGING = re.compile(r"^\.partial-(\d+)-[0-9a-f]+$")


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:               # someone else's live process
        return True
    return True


def _fsync_dir(path: Path) -> None:
    # the renames reach the disk in order (where the platform can open a directory)
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def file_digest(path: Path) -> dict:
    """Size and SHA-256 of a file, or of every file under a folder (for the marker's listing)."""
    if path.is_dir():
        return {p.relative_to(path).as_posix(): file_digest(p)
                for p in sorted(path.rglob("*")) if p.is_file()}
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return {"bytes": path.stat().st_size, "sha256": h.hexdigest()}


class OutputFolder:
    """Context manager staging one run's outputs; :meth:`commit` moves them into ``out``."""

    def __init__(self, out):
        self.out = Path(out)
        self.staging: Path | None = None
        self._created = False

    def __enter__(self) -> OutputFolder:
        if self.out.exists() and not self.out.is_dir():
            raise ValueError(f"--out {self.out} is a file; expected a folder for the results")
        self._created = not self.out.exists()
        self.out.mkdir(parents=True, exist_ok=True)
        self._remove_stale()
        self.staging = self.out / f".partial-{os.getpid()}-{secrets.token_hex(4)}"
        self.staging.mkdir()
        return self

    def _remove_stale(self) -> None:
        for entry in self.out.iterdir():
            m = _STAGING.match(entry.name)
            if m and entry.is_dir() and not _alive(int(m.group(1))):
                log.info("removing %s, left by an interrupted run", entry)
                shutil.rmtree(entry, ignore_errors=True)

    def path(self, name: str) -> Path:
        """Where to write output ``name`` now (inside the staging folder)."""
        if name not in OUTPUT_NAMES:
            raise ValueError(f"{name!r} is not an output of a run; expected one of {OUTPUT_NAMES}")
        return self.staging / name

    def listing(self) -> dict:
        """Size and SHA-256 of every staged output except the marker."""
        return {name: file_digest(self.staging / name) for name in OUTPUT_NAMES
                if name != MARKER and (self.staging / name).exists()}

    def commit(self) -> None:
        """Move the staged outputs into ``out``; the marker (summary.json) last."""
        if not (self.staging / MARKER).is_file():
            raise RuntimeError("commit() before summary.json was written: nothing to mark the "
                               "run complete")
        (self.out / MARKER).unlink(missing_ok=True)
        _fsync_dir(self.out)
        for name in OUTPUT_NAMES:
            if name == MARKER:
                continue
            src, dst = self.staging / name, self.out / name
            if dst.is_dir() and not dst.is_symlink():
                # os.replace cannot put a folder over a non-empty one: move the old one aside
                old = self.staging / f".old-{name}"
                os.replace(dst, old)
            elif dst.exists() or dst.is_symlink():
                if not src.exists():
                    dst.unlink()          # stale output from an earlier run
            if src.exists():
                os.replace(src, dst)
        _fsync_dir(self.out)
        os.replace(self.staging / MARKER, self.out / MARKER)
        _fsync_dir(self.out)

    def __exit__(self, exc_type, exc, tb) -> None:
        if self.staging is not None:
            shutil.rmtree(self.staging, ignore_errors=True)
        if exc_type is not None and self._created:
            try:
                self.out.rmdir()          # only if empty: we made it, and nothing came of it
            except OSError:
                pass
