"""Find scenes, decide which need analysing again, run ``analyze`` on those.

A scene is a folder holding a ``scene.toml``, found recursively under each path given. Its
analysis lives in ``OUT/scenes/<name>/`` (the analyze output folder) beside a
``fingerprint.json``: the sha256 of the scene.toml, of every other file in the scene
folder (frames, timestamps; names and contents) and the foldvision version. A scene is
analysed again when that folder has no complete ``summary.json``, no fingerprint, or a
fingerprint that differs. The fingerprint is written only after analyze committed its
folder, so a run interrupted in between leaves a folder the next run redoes.

A scene that cannot be analysed (bad scene.toml, no frames, a kind with no kernel yet) is
kept as failed, with the reason; it never drops out of the report.
"""
from __future__ import annotations

import hashlib
import json
import logging
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from .. import __version__
from ..io import write_json_atomic

log = logging.getLogger(__name__)

FINGERPRINT = "fingerprint.json"


@dataclass(frozen=True)
class SceneRef:
    """A scene folder and the name its results go under."""

    name: str
    folder: Path


@dataclass
class AnalyzedScene:
    """One scene's analysis (or why there is none)."""

    name: str
    folder: Path
    out: Path
    status: str                       # "ok" or "failed"
    reason: str = ""
    kind: str | None = None
    summary: dict = field(default_factory=dict)
    reanalyzed: bool = False

    @property
    def ok(self) -> bool:
        return self.status == "ok"


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("_") or "scene"


def find_scenes(paths) -> list[SceneRef]:
    """Every scene folder under ``paths`` (a scene folder itself, or folders holding some).

    Names are the folder's path relative to the path given ("a/b" -> "a__b"); a path that
    holds no scene at all raises FileNotFoundError naming it.
    """
    refs, seen, names = [], set(), set()
    for raw in paths:
        root = Path(raw)
        if root.is_file() and root.name == "scene.toml":
            root = root.parent
        if not root.exists():
            raise FileNotFoundError(f"{root}: no such file or folder (expected a scene folder "
                                    "or a folder of scenes)")
        tomls = [root / "scene.toml"] if (root / "scene.toml").is_file() else \
            sorted(root.rglob("scene.toml"))
        if not tomls:
            raise FileNotFoundError(f"{root}: no scene.toml in it or below it")
        for toml in tomls:
            folder = toml.parent.resolve()
            if folder in seen:
                continue
            seen.add(folder)
            rel = toml.parent.relative_to(root) if toml.parent != root else Path(root.name)
            name = _safe("__".join(rel.parts) or root.resolve().name)
            base, k = name, 2
            while name in names:
                name, k = f"{base}_{k}", k + 1
            names.add(name)
            refs.append(SceneRef(name, folder))
    return refs


def fingerprint(folder: Path) -> dict:
    """sha256 over the scene folder's own files (not its sub-folders) and the version."""
    h = hashlib.sha256()
    files = sorted(p for p in Path(folder).iterdir() if p.is_file())
    for p in files:
        h.update(p.name.encode() + b"\0")
        with open(p, "rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                h.update(chunk)
        h.update(b"\0")
    return {"foldvision": __version__, "files": len(files), "sha256": h.hexdigest()}


def _read_summary(out: Path) -> dict | None:
    try:
        summary = json.loads((out / "summary.json").read_text())
    except (OSError, ValueError):
        return None
    return summary if summary.get("complete") is True else None


def staleness(ref: SceneRef, out: Path) -> str | None:
    """Why the results in ``out`` cannot be reused (None: they can)."""
    summary = _read_summary(out)
    if summary is None:
        return "no complete summary.json"
    try:
        stored = json.loads((out / FINGERPRINT).read_text())
    except (OSError, ValueError):
        return "no fingerprint"
    now = fingerprint(ref.folder)
    if stored.get("foldvision") != now["foldvision"]:
        return f"foldvision version changed ({stored.get('foldvision')} -> {now['foldvision']})"
    if stored.get("sha256") != now["sha256"]:
        return "scene.toml or frames changed"
    return None


def analyze_scene(ref: SceneRef, scenes_dir: Path, *, force: bool = False, jobs: int = 1,
                  overlays: int = 4, kernels=None,
                  progress: Callable[[int, int], None] | None = None) -> AnalyzedScene:
    """Reuse or (re)make one scene's analysis; failures become a failed AnalyzedScene."""
    from ..pipeline import run_scene
    from ..scene import load_scene

    out = Path(scenes_dir) / ref.name
    why = "forced" if force else staleness(ref, out)
    if why is None:
        summary = _read_summary(out)
        log.info("%s: up to date, reusing %s", ref.name, out)
        return AnalyzedScene(ref.name, ref.folder, out, "ok", kind=summary["scene"]["kind"],
                             summary=summary)
    try:
        scene = load_scene(ref.folder)
    except (ValueError, OSError) as exc:
        return AnalyzedScene(ref.name, ref.folder, out, "failed", f"scene.toml: {exc}")
    log.info("%s: analysing (%s)", ref.name, why)
    try:
        result = run_scene(scene, out, jobs=jobs, overlays=overlays, kernels=kernels,
                           progress=progress, command=f"foldvision report ({ref.folder})")
    except Exception as exc:  # noqa: BLE001 - one scene's failure is reported, not fatal
        if not isinstance(exc, (ValueError, OSError)):
            log.debug("%s: analyze raised", ref.name, exc_info=True)
            exc = f"{type(exc).__name__}: {exc}"
        log.warning("%s: analyze failed: %s", ref.name, exc)
        from ..pipeline.run import _plain

        # the scene as read (not a result): lets the report place it, e.g. a stack's L / l_eg
        return AnalyzedScene(ref.name, ref.folder, out, "failed", str(exc), kind=scene.kind,
                             summary={"complete": False, "scene": _plain(scene.as_dict())})
    write_json_atomic(out / FINGERPRINT, fingerprint(ref.folder))
    # read back what was written: a reused and a fresh analysis then give the same report
    summary = _read_summary(out) or result.summary
    return AnalyzedScene(ref.name, ref.folder, out, "ok", kind=scene.kind, summary=summary,
                         reanalyzed=True)
