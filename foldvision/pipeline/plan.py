"""Which stages a scene needs: its kind and ``[outputs] want`` -> a :class:`Plan`.

A stage that no requested output needs is not in the plan, and every stage in it says why
it is there (``foldvision analyze SCENE --plan`` prints exactly that). Asking a fold scene
only for ``H`` leaves contact finding out of the kernel's ``want``; a scene without l_eg
(neither given nor computable from the material) has no ``scale_by_l_eg`` stage.

The per-frame kernel of a kind is looked up in :data:`KERNELS` first (tests and callers can
put a stand-in there, or pass ``kernels=`` to :func:`~foldvision.pipeline.run_scene`), then
imported lazily from the module named in :data:`KERNEL_SPECS`, so that importing the pipeline
never imports a kernel that is not written yet.

The fold kernel is called ``kernel(gray, *, want=plan.kernel_want, l_eg_px=...)``. ``want``
holds names from ``scene.OUTPUTS["fold"]`` that are measured per frame (:data:`FOLD_PER_FRAME`),
and ``"contacts"`` whenever any of them needs the lift-off and touch-down points; without
``"contacts"`` the kernel should not look for them (``H`` alone needs only the lower layer and
the centreline). ``l_eg_px`` is None when the scene gives no l_eg.

The cantilever kernel is called ``kernel(gray, *, mm_per_px, clamp_side, clamp_angle_deg,
clamp_xy_px, areal_weight, fit_elastica)`` (:class:`~.cantilever.CantileverOptions`): the
elastica is fitted only when ``l_eg`` or ``rigidity`` is wanted (the rigidity is W l_eg^3),
and rigidities need ``[sheet] areal_weight_N_m2``.

The unfold kernel is :func:`foldvision.track.locate_tip`, driven frame after frame by a
:class:`~foldvision.track.TipTracker` (:mod:`.unfold`); a stand-in takes its signature.
"""
from __future__ import annotations

import importlib
import importlib.util
from dataclasses import dataclass
from typing import Callable, Mapping

from ..scene import OUTPUTS, Scene

#: kind -> (module, function) of its per-frame kernel
KERNEL_SPECS = {"fold": ("foldvision.measure", "measure_fold_frame"),
                "cantilever": ("foldvision.cantilever", "measure_cantilever_frame"),
                "unfold": ("foldvision.track", "locate_tip"),
                "stack": ("foldvision.stack", "measure_stack_frame")}
#: kinds the pipeline cannot run yet, and the kernel module each is waiting for
PENDING_KINDS: dict[str, str] = {}
#: kind -> kernel callable, consulted before KERNEL_SPECS (a registry for stand-ins)
KERNELS: dict[str, Callable] = {}

#: per-frame outputs of a fold scene: what the fold kernel is asked for
FOLD_PER_FRAME = ("centerline", "contacts", "H", "b", "delta", "area", "end_angle", "curvature")
#: outputs that need the lift-off and touch-down points (H needs only the lower layer)
NEEDS_CONTACTS = frozenset({"centerline", "contacts", "b", "delta", "area", "end_angle",
                            "curvature"})
#: outputs of a cantilever scene that need the elastica fit
NEEDS_ELASTICA = frozenset({"l_eg", "rigidity"})


class UnsupportedKindError(ValueError):
    """A scene of a kind whose kernel does not exist yet; nothing was run or written."""


@dataclass(frozen=True)
class Stage:
    """One step of a plan; ``runs`` False for a step left out, ``reason`` says why either way."""

    name: str
    runs: bool
    reason: str
    #: steps the kernel takes on its own (switched by its ``want``) name the stage they are in
    inside: str | None = None

    def line(self, width: int = 18) -> str:
        indent = "  " if self.inside else ""
        name = f"{indent}{self.name}".ljust(width)
        return f"  {'run ' if self.runs else 'skip'}  {name} {self.reason}"


@dataclass(frozen=True)
class Plan:
    """What :func:`~foldvision.pipeline.run_scene` will do for one scene, and why."""

    kind: str
    scene: str
    want: tuple[str, ...]          # as the scene asked (default: all its kind offers)
    measured: tuple[str, ...]      # per-frame outputs measured: wanted ones and their needs
    kernel: str                    # "module.function" of the per-frame kernel
    kernel_want: frozenset[str]    # what the kernel is asked for
    stages: tuple[Stage, ...]

    def runs(self, name: str) -> bool:
        """Whether stage ``name`` is in the plan (and runs)."""
        return any(s.name == name and s.runs for s in self.stages)

    @property
    def skipped(self) -> tuple[Stage, ...]:
        return tuple(s for s in self.stages if not s.runs)

    def describe(self) -> str:
        """The plan as text: a heading, then one line per stage saying why it is (not) in it."""
        asked = ", ".join(self.want)
        head = f"plan for {self.kind} scene {self.scene}\n  want: {asked}"
        return "\n".join([head] + [s.line() for s in self.stages])

    def as_dict(self) -> dict:
        return {"kind": self.kind, "want": list(self.want), "measured": list(self.measured),
                "kernel": self.kernel, "kernel_want": sorted(self.kernel_want),
                "stages": [{"name": s.name, "runs": s.runs, "reason": s.reason,
                            **({"inside": s.inside} if s.inside else {})} for s in self.stages]}


def _module_exists(name: str) -> bool:
    try:
        return importlib.util.find_spec(name) is not None
    except ModuleNotFoundError:           # a parent package is missing
        return False


def _supported() -> str:
    kinds = list(KERNEL_SPECS)
    return " and ".join([", ".join(kinds[:-1]), kinds[-1]] if len(kinds) > 1 else kinds)


def check_kind(kind: str, kernels: Mapping[str, Callable] | None = None) -> None:
    """Raise :class:`UnsupportedKindError` unless the pipeline can run a scene of ``kind``."""
    if kind in KERNEL_SPECS:
        return
    if kernels and kind in kernels or kind in KERNELS:
        raise UnsupportedKindError(
            f"a {kind} kernel was given, but the pipeline does not calibrate or tabulate {kind} "
            f"results yet; only {_supported()} scenes can be analyzed")
    module = PENDING_KINDS.get(kind, "?")
    state = ("exists, but the pipeline does not run it yet" if _module_exists(module)
             else "is not written yet")
    raise UnsupportedKindError(f"{kind} scenes are not supported yet: their kernel ({module}) "
                               f"{state}; only {_supported()} scenes can be analyzed")


def resolve_kernel(kind: str, kernels: Mapping[str, Callable] | None = None) -> Callable:
    """The per-frame kernel for ``kind``: from ``kernels``, :data:`KERNELS`, or imported lazily."""
    check_kind(kind, kernels)
    for registry in (kernels or {}, KERNELS):
        if kind in registry:
            return registry[kind]
    module, func = KERNEL_SPECS[kind]
    if not _module_exists(module):
        raise UnsupportedKindError(f"{kind} scenes are not supported yet: their kernel "
                                   f"{module}.{func} is not written yet")
    fn = getattr(importlib.import_module(module), func, None)
    if not callable(fn):
        raise UnsupportedKindError(f"{kind} scenes are not supported yet: {module} has no "
                                   f"function {func}")
    return fn


def plan_scene(scene: Scene, *, overlays: int = 4, n_frames: int | None = None,
               timed: bool | None = None, kernels: Mapping[str, Callable] | None = None) -> Plan:
    """The plan for ``scene``.

    Parameters
    ----------
    scene : Scene
        As read by :func:`~foldvision.scene.load_scene`.
    overlays : int
        QA overlays to draw (0: none).
    n_frames : int, optional
        Frames found (only for the plan's wording).
    timed : bool, optional
        Whether the frames have times; default: the scene gives fps or timestamps. (The
        pipeline passes True for a video, which has a rate of its own.)

    Raises
    ------
    UnsupportedKindError
        For a kind the pipeline cannot run yet.
    SceneError
        For a cantilever scene whose ``[clamp]`` gives only one of ``x_px``, ``y_px``.
    """
    check_kind(scene.kind, kernels)
    if scene.kind == "unfold":
        from .unfold import plan_unfold

        return plan_unfold(scene, overlays=overlays, n_frames=n_frames, kernels=kernels,
                           timed=True if timed is None else timed)
    if scene.kind == "stack":
        from .stack import plan_stack

        return plan_stack(scene, overlays=overlays, n_frames=n_frames, kernels=kernels,
                          timed=bool(scene.camera.fps or scene.camera.timestamps)
                          if timed is None else timed)
    if scene.kind == "cantilever":
        return _plan_cantilever(scene, overlays=overlays, n_frames=n_frames,
                                timed=bool(scene.camera.fps or scene.camera.timestamps)
                                if timed is None else timed, kernels=kernels)
    return _plan_fold(scene, overlays=overlays, n_frames=n_frames,
                      timed=bool(scene.camera.fps or scene.camera.timestamps) if timed is None
                      else timed, kernels=kernels)


def _plan_fold(scene: Scene, *, overlays: int, n_frames: int | None, timed: bool,
               kernels) -> Plan:
    want = set(scene.want)
    measured = want & set(FOLD_PER_FRAME)
    l_eg, mpp = scene.sheet.l_eg_mm, scene.camera.mm_per_px
    fit_l = "l_eg" in want and not l_eg
    if fit_l:
        measured |= {"centerline", "delta"}   # the shape fit reads both
    if "last_stable" in want:
        measured.add("delta")           # the sweep's rule reads the gap of each frame
    if "curvature" in measured:
        measured.add("centerline")      # curvature is written along the centreline
    if measured & NEEDS_CONTACTS:
        measured.add("contacts")
    measured_t = tuple(o for o in OUTPUTS["fold"] if o in measured)

    module, func = KERNEL_SPECS["fold"]
    given = (kernels and "fold" in kernels) or "fold" in KERNELS
    kernel = "(a kernel given by the caller)" if given else f"{module}.{func}"
    if not given and not _module_exists(module):
        kernel += " [not written yet: analyze will refuse to run]"
    need_contacts = sorted(measured & NEEDS_CONTACTS - {"contacts"})
    frames = f"{n_frames} files" if n_frames is not None else "every file"
    pattern = f"matching {scene.frames!r}" if scene.frames else "with an image extension"
    width = scene.sheet.width_m

    S = Stage
    stages = [
        S("read_frames", True, f"{frames} {pattern} in {scene.folder}, natural order; every "
                               f"one gets a row, readable or not"),
        S("measure_fold", bool(measured), f"per-frame kernel {kernel}, asked for "
                                          f"{', '.join(measured_t) or 'nothing'}"),
        S("table", bool(measured), "lower layer's line: heights and the table frame start here",
          "measure_fold"),
        S("centerline", bool(measured), "every fold output is read off the centreline",
          "measure_fold"),
        S("contacts", "contacts" in measured,
          f"lift-off and touch-down points, needed by {', '.join(need_contacts) or 'contacts'}"
          if "contacts" in measured else
          f"no requested output needs the contacts (want: {', '.join(scene.want)})",
          "measure_fold"),
        S("curvature", "curvature" in measured, "curvature requested" if "curvature" in measured
          else "curvature not requested", "measure_fold"),
        S("calibrate", bool(measured), f"px -> mm at {mpp:g} mm/px ([camera] mm_per_px)"
          + ("" if width or "area" not in measured else "; no [sheet] width_m, so no volume")),
        S("scale_by_l_eg", bool(l_eg and measured),
          f"_over_l columns with l_eg = {l_eg:.6g} mm ({scene.sheet.l_eg_source})" if l_eg else
          "no l_eg: give [sheet] l_eg_mm, or youngs_modulus_Pa, thickness_m and density_kg_m3"),
        S("report_timing", timed, "the frames have times (fps, timestamps or a video): "
                                  "nominal rate against timestamps" if timed else
          "stills without fps or timestamps"),
        S("write_measurements", True, "measurements.csv: one row per frame, status and message"),
        S("write_centerlines", "centerline" in measured,
          "centerlines.csv (centerline" + (", curvature" if "curvature" in measured else "")
          + " requested)" if "centerline" in measured else "centerline not requested"),
        S("last_stable", "last_stable" in want,
          "last_stable requested: the last ok frame of the decreasing gaps"
          if "last_stable" in want else "last_stable not requested"),
        S("fit_l_eg", fit_l, "l_eg requested and not given: the theory's fold at each frame's "
                             "gap fitted to its centreline (foldvision.fit.shape_l_eg), in "
                             "columns of its own" if fit_l else
          f"l_eg given ({scene.sheet.l_eg_source}); the whole-shape fit runs only without it"
          if "l_eg" in want else "l_eg not requested"),
        S("draw_overlays", overlays > 0, f"QA images of {overlays} frame(s) in overlays/"
          if overlays > 0 else "--overlays 0"),
        S("write_summary", True, "summary.json: scene-level results, the Scene, the plan; "
                                 "written last, it marks the run complete"),
    ]
    return Plan(kind="fold", scene=str(scene.path), want=tuple(scene.want), measured=measured_t,
                kernel=kernel, kernel_want=frozenset(measured), stages=tuple(stages))


def _kernel_name(kind: str, kernels) -> str:
    module, func = KERNEL_SPECS[kind]
    given = (kernels and kind in kernels) or kind in KERNELS
    kernel = "(a kernel given by the caller)" if given else f"{module}.{func}"
    if not given and not _module_exists(module):
        kernel += " [not written yet: analyze will refuse to run]"
    return kernel


def _plan_cantilever(scene: Scene, *, overlays: int, n_frames: int | None, timed: bool,
                     kernels) -> Plan:
    from .cantilever import CantileverOptions

    opts = CantileverOptions.from_scene(scene)      # raises SceneError for half a clamp point
    want = set(scene.want)
    measured = set(want)
    if "rigidity" in want:
        measured.add("l_eg")            # the rigidity per width is W l_eg^3
    if measured:
        measured.add("centerline")      # every output is read off the centreline
    measured_t = tuple(o for o in OUTPUTS["cantilever"] if o in measured)
    kernel = _kernel_name("cantilever", kernels)
    W = opts.areal_weight_N_m2
    fit = "l_eg" in measured
    rig = "rigidity" in want and W is not None
    frames = f"{n_frames} files" if n_frames is not None else "every file"
    pattern = f"matching {scene.frames!r}" if scene.frames else "with an image extension"
    l_given = scene.sheet.l_eg_mm
    needs_fit = sorted(want & NEEDS_ELASTICA)
    horizontal = ("" if opts.clamp_angle_deg == 0.0 else
                  f"; the clamp is at {opts.clamp_angle_deg:g} deg and Peirce's formula assumes "
                  f"a horizontal one (each row's message says so)")

    nothing = "nothing requested ([outputs] want is empty)"
    S = Stage
    stages = [
        S("read_frames", True, f"{frames} {pattern} in {scene.folder}, natural order; every "
                               f"one gets a row, readable or not"),
        S("measure_cantilever", bool(measured),
          f"per-frame kernel {kernel}, {opts.clamp_text()} ([clamp]); asked for "
          f"{', '.join(measured_t)}" if measured else nothing),
        S("segment", bool(measured), "the strip, its polarity and its medial path (found, not "
                                     "configured)" if measured else nothing,
          "measure_cantilever"),
        S("centerline", bool(measured), "sub-pixel centreline clamp -> free end: L, the tip and "
                                        "the chord angle; every output is read off it"
          if measured else nothing, "measure_cantilever"),
        S("peirce", "peirce" in measured,
          "Peirce's bending length from L and the chord angle" + horizontal
          if "peirce" in measured else "peirce not requested", "measure_cantilever"),
        S("elastica_fit", fit,
          f"heavy elastica fitted to the centreline with the clamp angle and L as measured, "
          f"needed by {', '.join(needs_fit)}" if fit else
          f"neither l_eg nor rigidity requested (want: {', '.join(scene.want) or 'nothing'})",
          "measure_cantilever"),
        S("rigidity", rig,
          f"per width, with W = {W:g} N/m^2 ([sheet] areal_weight_N_m2): W l_eg^3 (elastica)"
          + (" and W c^3 (Peirce)" if "peirce" in measured else "") if rig else
          "rigidity not requested" if "rigidity" not in want else
          "no [sheet] areal_weight_N_m2 (N/m^2), so no rigidity; l_eg"
          + (" and Peirce's c are" if "peirce" in measured else " is") + " still measured",
          "measure_cantilever"),
        S("calibrate", bool(measured), f"px -> mm at {scene.camera.mm_per_px:g} mm/px ([camera] "
                                       f"mm_per_px); tip and centreline in the clamp frame (x "
                                       f"along the overhang, y up)" if measured else nothing),
        S("compare_l_eg", bool(fit and l_given),
          f"the measured l_eg against [sheet] l_eg = {l_given:.6g} mm "
          f"({scene.sheet.l_eg_source}), in summary.json" if fit and l_given else
          "l_eg not measured" if not fit else
          "no l_eg in [sheet] to compare with (it is measured here)"),
        S("report_timing", timed, "the frames have times (fps, timestamps or a video): "
                                  "nominal rate against timestamps" if timed else
          "stills without fps or timestamps"),
        S("write_measurements", True, "measurements.csv: one row per frame, status and message"),
        S("write_centerlines", "centerline" in want,
          "centerlines.csv in the clamp frame, with theta and curvature (centerline requested)"
          if "centerline" in want else "centerline not requested"),
        S("draw_overlays", overlays > 0 and bool(measured),
          f"QA images of {min(overlays, n_frames) if n_frames is not None else overlays} "
          f"frame(s) in overlays/: centreline, clamp, chord, tip"
          if overlays > 0 and measured else "--overlays 0" if overlays <= 0 else
          "nothing measured to draw"),
        S("write_summary", True, "summary.json: scene-level results (means over the ok frames "
                                 "with uncertainties), the Scene, the plan; written last, it "
                                 "marks the run complete"),
    ]
    return Plan(kind="cantilever", scene=str(scene.path), want=tuple(scene.want),
                measured=measured_t, kernel=kernel, kernel_want=frozenset(measured),
                stages=tuple(stages))
