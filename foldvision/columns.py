"""Column names of every table foldvision writes: one registry, so docs and code cannot drift.

The pipeline, the report and the README all take their column names from here (as trackpy
takes its position columns from ``default_pos_columns``). Every name carries its unit as a
suffix (DESIGN.md, Outputs):

======================  ===============================================================
suffix                  unit
======================  ===============================================================
``_mm``, ``_mm2``,      millimetres, square and cubic millimetres
``_mm3``
``_s``, ``_m_s``        seconds, metres per second
``_per_mm``             per millimetre (curvature)
``_deg``                degrees
``_N_m``                newton metres: a bending rigidity per width (N m^2 per m of width)
``_px``                 image pixels (x = column, y = row, origin at the centre of pixel
                        (0, 0)); kept only for QA, to find a point on the frame
``_over_l``,            a length divided by l_eg (an area by l_eg^2)
``_over_l2``
======================  ===============================================================

An uncertainty sits beside its value as ``<name>_err_<unit>`` (one sigma).

Which columns a table has depends on what was asked for (``[outputs] want``) and what the
scene gives (l_eg, the sheet's width, a clock), never on what the frames turned out to
hold: a run whose every frame failed still has every column, and so does an empty table.

>>> fold_columns({"H"}, l_eg=False, width=False, timed=False)
['frame', 'file', 'status', 'message', 'H_mm', 'H_err_mm', 'table_tilt_deg', 'thickness_mm']
>>> empty_table(CENTERLINE_COLUMNS).columns.tolist()
['frame', 's_mm', 'x_mm', 'y_mm', 'theta', 'kappa_per_mm']
"""
from __future__ import annotations

from dataclasses import dataclass

import pandas as pd


@dataclass(frozen=True)
class Column:
    """One column: its name, the Scene output it belongs to, when it exists, what it holds."""

    name: str
    doc: str
    #: the ``[outputs] want`` entry that brings it in (a tuple: all of them); None: every
    #: table of the kind has it
    output: str | tuple[str, ...] | None = None
    #: what else the scene must give: "l_eg" (a known l_eg), "width" (the sheet's width),
    #: "timed" (fps, timestamps or a video), "areal_weight" (the sheet's weight per area);
    #: "" for nothing
    needs: str = ""

    @property
    def outputs(self) -> tuple[str, ...]:
        """The outputs that bring it in, all of which must be wanted (empty: always)."""
        if self.output is None:
            return ()
        return (self.output,) if isinstance(self.output, str) else tuple(self.output)


#: every per-frame table starts with these: every input frame has a row, and says why not
FRAME = (
    Column("frame", "frame index in the scene, from 0, in natural file order"),
    Column("file", "the frame's file name (``clip.avi#12`` for a video frame)"),
    Column("status", "``ok``, or a short reason the frame was not measured "
                     "(``empty_file``, ``truncated``, ``size_mismatch``, ``kernel_error``, ...)"),
    Column("message", "what went wrong, naming the file and what was expected; empty when ok"),
    Column("t_s", "time of the frame (s): its timestamp, else index / fps", needs="timed"),
)

FOLD = (
    Column("H_mm", "fold height: top of the centreline above the lower layer's centreline",
           "H"),
    Column("H_err_mm", "one-sigma uncertainty of H_mm", "H"),
    Column("b_mm", "free length: arc length of the centreline between the two contacts", "b"),
    Column("b_err_mm", "one-sigma uncertainty of b_mm", "b"),
    Column("delta_mm", "gap: distance along the table between the two contacts", "delta"),
    Column("delta_err_mm", "one-sigma uncertainty of delta_mm", "delta"),
    Column("area_mm2", "area enclosed by the fold and the lower layer", "area"),
    Column("area_err_mm2", "one-sigma uncertainty of area_mm2", "area"),
    Column("volume_mm3", "enclosed volume: area_mm2 times the sheet's width", "area", "width"),
    Column("volume_err_mm3", "one-sigma uncertainty of volume_mm3 (width taken as exact)",
           "area", "width"),
    Column("end_angle_deg", "tangent angle of the sheet at its end, in the table frame",
           "end_angle"),
    Column("dead_length_mm", "sheet lying flat on the lower layer past the touch-down point",
           "contacts"),
    Column("liftoff_x_px", "lift-off point, image column (QA)", "contacts"),
    Column("liftoff_y_px", "lift-off point, image row (QA)", "contacts"),
    Column("liftoff_err_mm", "one-sigma uncertainty of the lift-off point along the table",
           "contacts"),
    Column("touchdown_x_px", "touch-down point, image column (QA)", "contacts"),
    Column("touchdown_y_px", "touch-down point, image row (QA)", "contacts"),
    Column("touchdown_err_mm", "one-sigma uncertainty of the touch-down point along the table",
           "contacts"),
    Column("tip_x_px", "the sheet's end, image column (QA)", "contacts"),
    Column("tip_y_px", "the sheet's end, image row (QA)", "contacts"),
    Column("contact_method", "how the kernel located the contacts (its own name for it)",
           "contacts"),
    Column("table_tilt_deg", "tilt of the lower layer in the image; positive turns clockwise on "
                             "screen (row grows with column), as synth.Camera.tilt_deg"),
    Column("thickness_mm", "the sheet's apparent thickness across the lower layer"),
    Column("H_over_l", "H_mm / l_eg", "H", "l_eg"),
    Column("H_err_over_l", "H_err_mm / l_eg (the uncertainty of l_eg is not included)", "H",
           "l_eg"),
    Column("b_over_l", "b_mm / l_eg", "b", "l_eg"),
    Column("b_err_over_l", "b_err_mm / l_eg", "b", "l_eg"),
    Column("delta_over_l", "delta_mm / l_eg", "delta", "l_eg"),
    Column("delta_err_over_l", "delta_err_mm / l_eg", "delta", "l_eg"),
    Column("area_over_l2", "area_mm2 / l_eg^2", "area", "l_eg"),
    Column("dead_length_over_l", "dead_length_mm / l_eg", "contacts", "l_eg"),
)

#: long format, one row per centreline point; x, y in the table frame (see the pipeline)
CENTERLINE = (
    Column("frame", "frame index, as in measurements.csv"),
    Column("s_mm", "arc length from the lift-off point"),
    Column("x_mm", "position along the table from the lift-off point, +x along +image column"),
    Column("y_mm", "height above the lower layer's centreline (the theory's y = 0)"),
    Column("theta", "tangent angle (radians) in the table frame"),
    Column("kappa_per_mm", "curvature d theta / d s; NaN unless curvature was asked for"),
)

#: a cantilever frame (Peirce test); the clamp frame has its origin where the strip leaves the
#: clamp, x along the overhang (away from the clamp), y up
CANTILEVER = (
    Column("L_mm", "overhang: arc length of the centreline from the clamp to the free end"),
    Column("L_err_mm", "one-sigma uncertainty of L_mm (the free end's, along the strip)"),
    Column("tip_x_mm", "the free end, along the overhang from the clamp (clamp frame)"),
    Column("tip_y_mm", "the free end's height above the clamp (negative: below it)"),
    Column("chord_angle_deg", "droop of the clamp-to-tip chord below the horizontal, "
                              "atan(-tip_y / tip_x)"),
    Column("clamp_err_mm", "one-sigma uncertainty of the clamp point across the clamp's "
                           "direction"),
    Column("thickness_mm", "the strip's apparent thickness: FWHM of its band across the line"),
    Column("scatter_mm", "the centreline points' own scatter across the line"),
    Column("polarity", "``bright`` or ``dark``: the strip against its background (found)"),
    Column("clamp_x_px", "where the strip leaves the clamp, image column (QA)"),
    Column("clamp_y_px", "where the strip leaves the clamp, image row (QA)"),
    Column("tip_x_px", "the free end, image column (QA)"),
    Column("tip_y_px", "the free end, image row (QA)"),
    Column("peirce_bending_length_mm", "Peirce's bending length c = L (cos(theta/2) / "
                                       "(8 tan theta))^(1/3), theta the chord angle", "peirce"),
    Column("peirce_rigidity_N_m", "Peirce's bending rigidity per width, W c^3 (ASTM D1388)",
           ("peirce", "rigidity"), "areal_weight"),
    Column("l_eg_mm", "l_eg of the heavy elastica fitted to the whole centreline, with the "
                      "clamp angle as given and L as measured", "l_eg"),
    Column("l_eg_err_mm", "one-sigma uncertainty of l_eg_mm (scatter, correlated misfit, L "
                          "and the clamp point)", "l_eg"),
    Column("L_over_l", "L_mm / l_eg_mm: the overhang in units of the fitted l_eg", "l_eg"),
    Column("elastica_rms_mm", "RMS distance of the centreline points from the fitted elastica",
           "l_eg"),
    Column("elastica_status", "``ok``, ``failed`` (the fit did not converge) or ``not_run``",
           "l_eg"),
    Column("elastica_message", "the fit's own message", "l_eg"),
    Column("elastica_rigidity_N_m", "bending rigidity per width from the fit, W l_eg^3",
           ("l_eg", "rigidity"), "areal_weight"),
    Column("elastica_rigidity_err_N_m", "one-sigma uncertainty of elastica_rigidity_N_m "
                                        "(W taken as exact)", ("l_eg", "rigidity"),
           "areal_weight"),
)

#: centerlines.csv of a cantilever scene: the same columns, in the clamp frame
CANTILEVER_CENTERLINE = (
    Column("frame", "frame index, as in measurements.csv"),
    Column("s_mm", "arc length from the clamp"),
    Column("x_mm", "position along the overhang from the clamp (away from it)"),
    Column("y_mm", "height above the clamp (y up)"),
    Column("theta", "tangent angle (radians) from the horizontal, positive up (near the "
                    "clamp angle at s = 0)"),
    Column("kappa_per_mm", "curvature d theta / d s of the centreline's spline (negative: "
                           "bending down)"),
)

#: an unfolding clip: the tip (the sheet's free end) per frame, in the table frame of the
#: lower layer (x along it from the lift-off point, +x along +image column; y up from its
#: centreline), and its velocity from a smoothing differentiator (foldvision.speed)
UNFOLD = (
    Column("tip_x_mm", "the tip along the table from the lift-off point (+x along +image "
                       "column); the lift-off's own uncertainty is in summary.json", "tip"),
    Column("tip_x_err_mm", "one-sigma uncertainty of tip_x_mm (the tip's, per frame)", "tip"),
    Column("tip_y_mm", "the tip's height above the lower layer's centreline", "tip"),
    Column("tip_y_err_mm", "one-sigma uncertainty of tip_y_mm", "tip"),
    Column("tip_x_px", "the tip, image column (QA)", "tip"),
    Column("tip_y_px", "the tip, image row (QA)", "tip"),
    Column("tip_search", "how the tip was found: ``tracked`` (a window around the prediction "
                         "from earlier frames), ``full`` (a full-frame search) or ``flat`` "
                         "(along the table: the tip lies on it)", "tip"),
    Column("tip_vx_m_s", "the tip's velocity along the table (+x as tip_x_mm)", "speed"),
    Column("tip_vx_err_m_s", "one-sigma uncertainty of tip_vx_m_s (from the position noise)",
           "speed"),
    Column("tip_vy_m_s", "the tip's velocity upwards", "speed"),
    Column("tip_vy_err_m_s", "one-sigma uncertainty of tip_vy_m_s", "speed"),
    Column("tip_speed_m_s", "the tip's speed, |(tip_vx, tip_vy)|", "speed"),
    Column("tip_speed_err_m_s", "one-sigma uncertainty of tip_speed_m_s", "speed"),
    Column("tip_x_over_l", "tip_x_mm / l_eg", "tip", "l_eg"),
    Column("tip_y_over_l", "tip_y_mm / l_eg", "tip", "l_eg"),
)

#: a fold scene whose l_eg is inferred from its shapes (stage fit_l_eg): columns of their own,
#: never fed back into b or delta
SHAPE_FIT = (
    Column("l_eg_fit_mm", "l_eg of the theory fold (at the frame's measured gap) fitted to its "
                          "whole centreline; a check on the theory, never used for b or delta",
           "l_eg"),
    Column("l_eg_fit_err_mm", "one-sigma uncertainty of l_eg_fit_mm (profile of the residual)",
           "l_eg"),
    Column("shape_residual_mm", "RMS distance of the centreline from that fitted theory fold "
                                "(large: a frame the ideal theory does not describe)", "l_eg"),
)

#: a stack frame; ``needs`` "side" / "top" (the scene's [stack] view) pick the view's columns
STACK = (
    Column("n_folds", "fold count: U-turns (side view) or log2(2 pi / sector angle) rounded "
                      "(top view); -1 when not measured", "fold_count"),
    Column("method", "how the count was made (the kernel's own words)", "fold_count"),
    Column("thickness_mm", "the sheet's apparent thickness (side view)", "fold_count", "side"),
    Column("fold_length_mean_mm", "mean over the U-turns of the sheet each uses (gap + b); "
                                  "every U-turn's in folds.csv", "fold_lengths", "side"),
    Column("fold_length_min_mm", "shortest U-turn (gap + b)", "fold_lengths", "side"),
    Column("fold_length_max_mm", "longest U-turn (gap + b)", "fold_lengths", "side"),
    Column("sector_angle_deg", "angle between the sector's two straight edges", "fold_count",
           "top"),
    Column("sector_angle_err_deg", "one-sigma uncertainty of sector_angle_deg (the edge lines' "
                                   "residuals)", "fold_count", "top"),
    Column("sector_angle_area_deg", "the angle again from the area, 2 A / R^2 (a check)",
           "fold_count", "top"),
    Column("n_folds_continuous", "log2(2 pi / sector angle): an integer for a disc folded in "
                                 "halves", "fold_count", "top"),
    Column("n_folds_continuous_err", "one-sigma uncertainty of n_folds_continuous",
           "fold_count", "top"),
    Column("radius_mm", "the arc's radius about the apex: the disc's radius", "fold_count",
           "top"),
    Column("radius_err_mm", "one-sigma uncertainty of radius_mm", "fold_count", "top"),
    Column("apex_x_px", "the sector's apex, image column (QA)", "fold_count", "top"),
    Column("apex_y_px", "the sector's apex, image row (QA)", "fold_count", "top"),
)

#: folds.csv of a side-view stack: one row per U-turn of every ok frame; u along the table
FOLD_LENGTHS = (
    Column("frame", "frame index, as in measurements.csv"),
    Column("fold", "U-turn number in the frame, left to right"),
    Column("end", "``left`` or ``right``: the side the U-turn's nose bulges to"),
    Column("gap_mm", "distance along the table between its lift-off and its touch-down"),
    Column("b_mm", "arc length of its centreline from lift-off to touch-down"),
    Column("fold_length_mm", "the sheet the fold uses: gap + b"),
    Column("fold_length_err_mm", "one-sigma uncertainty of fold_length_mm"),
    Column("H_mm", "its top above the centreline of the layer it lifts off"),
    Column("liftoff_x_px", "lift-off point, image column (QA)"),
    Column("liftoff_err_mm", "one-sigma uncertainty of the lift-off along the table"),
    Column("touchdown_x_px", "touch-down point, image column (QA)"),
    Column("touchdown_err_mm", "one-sigma uncertainty of the touch-down along the table"),
    Column("fold_length_over_l", "fold_length_mm / l_eg (the theory's range: 4.78 to 7.17)",
           needs="l_eg"),
)

FRAME_COLUMNS = tuple(c.name for c in FRAME if not c.needs)
CENTERLINE_COLUMNS = tuple(c.name for c in CENTERLINE)
#: registry by kind, for the README and the report
BY_KIND = {"fold": FRAME + FOLD, "cantilever": FRAME + CANTILEVER, "unfold": FRAME + UNFOLD,
           "stack": FRAME + STACK}
#: centerlines.csv by kind (same names, each in its kind's own frame)
CENTERLINE_BY_KIND = {"fold": CENTERLINE, "cantilever": CANTILEVER_CENTERLINE}


def err(name: str) -> str:
    """The uncertainty column of a value column: ``H_mm`` -> ``H_err_mm``.

    >>> err("H_mm"), err("area_mm2"), err("delta_over_l"), err("peirce_rigidity_N_m")
    ('H_err_mm', 'area_err_mm2', 'delta_err_over_l', 'peirce_rigidity_err_N_m')
    """
    for unit in ("_over_l2", "_over_l", "_mm3", "_mm2", "_mm", "_deg", "_m_s", "_s", "_N_m"):
        if name.endswith(unit):
            return name[: -len(unit)] + "_err" + unit
    raise ValueError(f"column {name!r} carries no unit suffix; cannot name its uncertainty")


def select(columns, wanted: set[str] | frozenset[str], *, l_eg: bool, width: bool,
           timed: bool, areal_weight: bool = False) -> list[str]:
    """Names of ``columns`` that a table has for these outputs and this scene."""
    have = {"": True, "l_eg": l_eg, "width": width, "timed": timed,
            "areal_weight": areal_weight}
    return [c.name for c in columns
            if all(o in wanted for o in c.outputs) and have[c.needs]]


def fold_columns(wanted, *, l_eg: bool, width: bool, timed: bool) -> list[str]:
    """Columns of a fold scene's ``measurements.csv``, in order.

    ``wanted`` are the per-frame outputs measured (the plan's, requested ones and those
    they imply); ``l_eg``, ``width`` and ``timed`` say whether the scene gives l_eg, the
    sheet's width and a clock.
    """
    return select(FRAME + FOLD, set(wanted), l_eg=l_eg, width=width, timed=timed)


def cantilever_columns(wanted, *, areal_weight: bool, timed: bool) -> list[str]:
    """Columns of a cantilever scene's ``measurements.csv``, in order.

    ``wanted`` are the outputs measured (the plan's: ``rigidity`` brings in ``l_eg``);
    rigidities need the areal weight (``[sheet] areal_weight_N_m2``).

    >>> cantilever_columns({"peirce"}, areal_weight=False, timed=False)[4:9]
    ['L_mm', 'L_err_mm', 'tip_x_mm', 'tip_y_mm', 'chord_angle_deg']
    >>> [c for c in cantilever_columns({"peirce", "rigidity", "l_eg"}, areal_weight=True,
    ...                                timed=False) if c.endswith("_N_m")]
    ['peirce_rigidity_N_m', 'elastica_rigidity_N_m', 'elastica_rigidity_err_N_m']
    """
    return select(FRAME + CANTILEVER, set(wanted), l_eg=False, width=False, timed=timed,
                  areal_weight=areal_weight)


def unfold_columns(wanted, *, l_eg: bool, timed: bool = True) -> list[str]:
    """Columns of an unfold scene's ``measurements.csv``, in order (``speed`` needs ``tip``).

    >>> unfold_columns({"tip", "speed"}, l_eg=False)[4:8]
    ['t_s', 'tip_x_mm', 'tip_x_err_mm', 'tip_y_mm']
    """
    return select(FRAME + UNFOLD, set(wanted), l_eg=l_eg, width=False, timed=timed)


def stack_columns(wanted, *, view: str, timed: bool) -> list[str]:
    """Columns of a stack scene's ``measurements.csv`` for its view (``side`` or ``top``).

    >>> stack_columns({"fold_count"}, view="top", timed=False)[4:7]
    ['n_folds', 'method', 'sector_angle_deg']
    """
    have = {"": True, "timed": timed, "side": view == "side", "top": view == "top"}
    return [c.name for c in FRAME + STACK
            if all(o in wanted for o in c.outputs) and have.get(c.needs, False)]


def fold_length_columns(*, l_eg: bool) -> list[str]:
    """Columns of a side-view stack's ``folds.csv``."""
    return [c.name for c in FOLD_LENGTHS if not c.needs or (c.needs == "l_eg" and l_eg)]


def empty_table(columns) -> pd.DataFrame:
    """A table with these columns and no rows (what "nothing measured" looks like)."""
    return pd.DataFrame({name: pd.Series(dtype=_dtype(name)) for name in columns})


#: columns holding text (all others are numbers, and carry a unit)
TEXT_COLUMNS = frozenset({"file", "status", "message", "contact_method", "polarity", "tip_search",
                          "elastica_status", "elastica_message", "method", "end"})


def _dtype(name: str) -> str:
    if name in ("frame", "n_folds", "fold"):
        return "int64"
    if name in TEXT_COLUMNS:
        return "object"
    return "float64"


def markdown(kind: str = "fold") -> str:
    """The columns of a kind's ``measurements.csv`` as a Markdown table (README, report)."""
    lines = ["| column | what | present when |", "| --- | --- | --- |"]
    for c in BY_KIND[kind]:
        when = [f"`{o}` is wanted" for o in c.outputs]
        when += {"l_eg": ["l_eg is known"], "width": ["the width is known"],
                 "timed": ["the frames have times"],
                 "areal_weight": ["the areal weight is known"], "side": ["the view is side"],
                 "top": ["the view is top"], "": []}[c.needs]
        lines.append(f"| `{c.name}` | {c.doc} | {' and '.join(when) or 'always'} |")
    return "\n".join(lines)
