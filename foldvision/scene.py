"""``scene.toml`` -> :class:`Scene`: validated once, frozen, then unpacked by the pipeline.

A scene is a folder of frames with a ``scene.toml`` (contract: ``DESIGN.md``). Every key
is checked before any work starts: a missing required key, a wrong type, a non-physical
value or an unknown key (with the closest valid name suggested) raises :class:`SceneError`
naming the file and the key.

``[meta]`` is free-form provenance (how a synthetic scene was made, who filmed it) and is
carried along unread.
"""
from __future__ import annotations

import difflib
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .theory.material import elastogravity_length

KINDS = ("fold", "unfold", "stack", "cantilever")

#: what each kind can produce; ``[outputs] want`` picks a subset
OUTPUTS = {
    "fold": ("centerline", "contacts", "H", "b", "delta", "area", "end_angle", "curvature",
             "l_eg", "last_stable"),
    "unfold": ("tip", "speed", "peak_speed", "chronophotograph"),
    "stack": ("fold_count", "fold_lengths"),
    "cantilever": ("centerline", "l_eg", "peirce", "rigidity"),
}

_SCHEMA: dict[str, dict[str, type | tuple]] = {
    "": {"kind": str, "frames": str},
    "camera": {"mm_per_px": float, "fps": float, "timestamps": str},
    "sheet": {"l_eg_mm": float, "youngs_modulus_Pa": float, "thickness_m": float,
              "density_kg_m3": float, "poisson_ratio": float, "width_m": float,
              "length_m": float, "radius_m": float, "areal_weight_N_m2": float},
    "outputs": {"want": list},
    "clamp": {"side": str, "angle_deg": float, "x_px": float, "y_px": float},
    "stack": {"view": str},
}
_TABLES = set(_SCHEMA) - {""} | {"meta"}


class SceneError(ValueError):
    """A scene.toml that cannot be used; the message names the file and the key."""


@dataclass(frozen=True)
class Camera:
    mm_per_px: float
    fps: float | None = None
    timestamps: str | None = None   # a CSV beside the frames: frame, t_s


@dataclass(frozen=True)
class Sheet:
    l_eg_mm: float | None = None
    youngs_modulus_Pa: float | None = None
    thickness_m: float | None = None
    density_kg_m3: float | None = None
    poisson_ratio: float | None = None
    width_m: float | None = None
    length_m: float | None = None
    radius_m: float | None = None
    areal_weight_N_m2: float | None = None
    l_eg_source: str = "unknown"    # "given", "material" or "unknown"


@dataclass(frozen=True)
class Clamp:
    side: str = "left"
    angle_deg: float = 0.0
    x_px: float | None = None
    y_px: float | None = None


@dataclass(frozen=True)
class Scene:
    path: Path
    kind: str
    frames: str | None
    camera: Camera
    sheet: Sheet
    want: tuple[str, ...]
    clamp: Clamp | None = None
    stack_view: str | None = None
    meta: dict = field(default_factory=dict)

    @property
    def folder(self) -> Path:
        return self.path.parent

    @property
    def l_eg_mm(self) -> float | None:
        return self.sheet.l_eg_mm

    def as_dict(self) -> dict[str, Any]:
        """The Scene as read (for summary.json)."""
        from dataclasses import asdict

        d = asdict(self)
        d["path"] = str(self.path)
        return d


def _where(path: Path, table: str, key: str) -> str:
    return f"{path}: [{table}] {key}" if table else f"{path}: {key}"


def _suggest(name: str, options) -> str:
    close = difflib.get_close_matches(name, list(options), n=1, cutoff=0.5)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _typed(path: Path, table: str, key: str, value, kind):
    where = _where(path, table, key)
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise SceneError(f"{where} must be a number, got {value!r}")
        v = float(value)
        if not math.isfinite(v):
            raise SceneError(f"{where} must be finite, got {value!r}")
        return v
    if not isinstance(value, kind):
        raise SceneError(f"{where} must be a {kind.__name__}, got {type(value).__name__} {value!r}")
    return value


def _positive(path: Path, table: str, key: str, value: float | None) -> None:
    if value is not None and not value > 0:
        raise SceneError(f"{_where(path, table, key)} must be positive, got {value!r}")


def load_scene(path) -> Scene:
    """Read and validate ``path`` (a scene.toml, or a folder holding one)."""
    path = Path(path)
    if path.is_dir():
        path = path / "scene.toml"
    if not path.is_file():
        raise SceneError(f"{path}: no scene.toml here (a scene is a folder of frames with a scene.toml)")
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"{path}: not valid TOML: {exc}") from None
    except UnicodeDecodeError:
        raise SceneError(f"{path}: not a UTF-8 text file") from None
    return _validate(path, raw)


def _validate(path: Path, raw: dict) -> Scene:
    clean: dict[str, dict] = {"": {}}
    for key, value in raw.items():
        if isinstance(value, dict):
            if key not in _TABLES:
                raise SceneError(f"{path}: unknown table [{key}]{_suggest(key, _TABLES)}")
            clean[key] = value
        elif key in _SCHEMA[""]:
            clean[""][key] = value
        else:
            options = list(_SCHEMA[""]) + sorted(_TABLES)
            raise SceneError(f"{path}: unknown key {key!r}{_suggest(key, options)}")
    parsed: dict[str, dict] = {}
    for table, values in clean.items():
        if table == "meta":
            continue
        schema = _SCHEMA[table]
        parsed[table] = {}
        for key, value in values.items():
            if key not in schema:
                raise SceneError(f"{_where(path, table, key)}: unknown key{_suggest(key, schema)}; "
                                 f"[{table or 'top level'}] takes {', '.join(schema)}")
            parsed[table][key] = _typed(path, table, key, value, schema[key])

    kind = parsed[""].get("kind")
    if kind is None:
        raise SceneError(f"{path}: kind is required (one of {', '.join(KINDS)})")
    if kind not in KINDS:
        raise SceneError(f"{path}: kind must be one of {', '.join(KINDS)}, got {kind!r}{_suggest(kind, KINDS)}")

    cam = parsed.get("camera", {})
    if "mm_per_px" not in cam:
        raise SceneError(f"{path}: [camera] mm_per_px is required (the image scale)")
    _positive(path, "camera", "mm_per_px", cam["mm_per_px"])
    _positive(path, "camera", "fps", cam.get("fps"))
    if kind == "unfold" and "fps" not in cam and "timestamps" not in cam:
        raise SceneError(f"{path}: [camera] fps is required for an unfold scene (or give timestamps)")
    camera = Camera(**cam)

    sheet = _sheet(path, parsed.get("sheet", {}), kind)

    want = parsed.get("outputs", {}).get("want")
    offered = OUTPUTS[kind]
    if want is None:
        want = offered
    else:
        for w in want:
            if not isinstance(w, str) or w not in offered:
                raise SceneError(f"{_where(path, 'outputs', 'want')}: {w!r} is not an output of a "
                                 f"{kind} scene{_suggest(str(w), offered)}; it offers {', '.join(offered)}")
    clamp = None
    if "clamp" in parsed or kind == "cantilever":
        c = parsed.get("clamp", {})
        side = c.get("side", "left")
        if side not in ("left", "right"):
            raise SceneError(f"{_where(path, 'clamp', 'side')} must be 'left' or 'right', got {side!r}")
        ang = c.get("angle_deg", 0.0)
        if not -90.0 < ang <= 90.0:
            raise SceneError(f"{_where(path, 'clamp', 'angle_deg')} must lie in (-90, 90], got {ang!r}")
        clamp = Clamp(side=side, angle_deg=ang, x_px=c.get("x_px"), y_px=c.get("y_px"))
    view = parsed.get("stack", {}).get("view")
    if kind == "stack":
        view = view or "side"
        if view not in ("side", "top"):
            raise SceneError(f"{_where(path, 'stack', 'view')} must be 'side' or 'top', got {view!r}")
    return Scene(path=path, kind=kind, frames=parsed[""].get("frames"), camera=camera,
                 sheet=sheet, want=tuple(want), clamp=clamp, stack_view=view,
                 meta=dict(clean.get("meta", {})))


_MATERIAL_KEYS = ("youngs_modulus_Pa", "thickness_m", "density_kg_m3")


def _sheet(path: Path, s: dict, kind: str) -> Sheet:
    for key in ("l_eg_mm", "youngs_modulus_Pa", "thickness_m", "density_kg_m3", "width_m",
                "length_m", "radius_m", "areal_weight_N_m2"):
        _positive(path, "sheet", key, s.get(key))
    nu = s.get("poisson_ratio")
    if nu is not None and not -1.0 < nu <= 0.5:
        raise SceneError(f"{_where(path, 'sheet', 'poisson_ratio')} must lie in (-1, 0.5], got {nu!r}")
    have = [k for k in _MATERIAL_KEYS if k in s]
    from_material = None
    if have and len(have) < len(_MATERIAL_KEYS):
        missing = [k for k in _MATERIAL_KEYS if k not in s]
        raise SceneError(f"{path}: [sheet] gives {', '.join(have)} but l_eg from the material also "
                         f"needs {', '.join(missing)} (or give l_eg_mm directly)")
    if len(have) == len(_MATERIAL_KEYS):
        from_material = 1e3 * elastogravity_length(s["youngs_modulus_Pa"], s["thickness_m"],
                                                   s["density_kg_m3"], s.get("poisson_ratio", 0.0))
    given = s.get("l_eg_mm")
    if given is not None and from_material is not None and abs(given / from_material - 1) > 0.02:
        raise SceneError(f"{path}: [sheet] l_eg_mm = {given:g} disagrees with the material's "
                         f"l_eg = {from_material:.4g} mm by more than 2%; give one or make them agree")
    l_eg = given if given is not None else from_material
    source = "given" if given is not None else ("material" if from_material else "unknown")
    return Sheet(**{**s, "l_eg_mm": l_eg}, l_eg_source=source)


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} to TOML")


def dump_scene_toml(doc: dict, comment: str = "") -> str:
    """Serialise a scene dict ({key: value, table: {key: value}}) as TOML text."""
    lines = [f"# {c}" for c in comment.splitlines()] if comment else []
    for k, v in doc.items():
        if not isinstance(v, dict):
            lines.append(f"{k} = {_toml_value(v)}")
    for k, v in doc.items():
        if isinstance(v, dict):
            lines.append("")
            lines.append(f"[{k}]")
            lines.extend(f"{kk} = {_toml_value(vv)}" for kk, vv in v.items())
    return "\n".join(lines) + "\n"
