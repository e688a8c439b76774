"""The clip's lower-layer line must not be pulled by frames where the fold's end still lies
on the layer (two layers seen as one, twice as thick and half a layer high), nor by lines
fitted along the table's edge or inside its top; the side the fold lies on comes from the
fold itself."""
import dataclasses
from pathlib import Path

import cv2
import numpy as np

from foldvision.io import Frame
from foldvision.kernels import Table
from foldvision.scene import load_scene
from foldvision.track.layer import (combine_tables, contrasted, default_liftoff,
                                    find_unfold_table, fold_foot, free_side, on_layer,
                                    with_fold_side)

CLIP = Path(__file__).resolve().parents[1] / "sample_frames" / "unfold_l34mm"


def test_a_doubled_layer_before_release_does_not_move_the_clip_line():
    scene = load_scene(CLIP)
    files = sorted(CLIP.glob("frame_*.png"))
    images = [cv2.imread(str(files[i]), cv2.IMREAD_UNCHANGED) for i in (0, len(files) // 2, -1)]
    table, why = find_unfold_table(images)
    assert table is not None, why
    thickness_px = scene.sheet.thickness_m * 1e3 / scene.camera.mm_per_px
    # one physical layer, not the two stacked before release (which read ~2x)
    assert abs(table.thickness_px - thickness_px) < 0.15 * thickness_px
    # the line through the consistent frames: sub-pixel scatter (the doubled frame gave 0.98 px)
    assert table.rms_px < 0.2
    # and the same line as the frame at rest alone, where the sheet lies flat
    alone, _ = find_unfold_table(images[-1:])
    mid = images[0].shape[1] / 2
    assert abs((table.row0 + table.slope * mid) - (alone.row0 + alone.slope * mid)) < 0.2


def _line(row, thickness, levels, cols=(4.0, 428.0), rms=0.04):
    return Table(row, 0.0, thickness, 0.85, -1, rms, levels=levels, layer_columns=cols)


def test_lines_on_the_table_edge_or_top_do_not_set_the_layer():
    # three frames see the layer (a band darker than the background and than the table), two
    # the table's edge with a band of the background's grey and a guessed thickness, one a
    # band of the table's grey inside the table's top, one a collapsed fit (S = -22)
    layer = (0.72, 0.21, 0.39)
    found = [_line(243.9, 4.1, layer, (4.0, 150.0)), _line(243.95, 4.0, layer, (4.0, 190.0)),
             _line(243.88, 4.15, layer),
             _line(242.9, 6.0, (0.78, 0.777, 0.42), (212.0, 428.0)),
             _line(242.6, 6.6, (0.78, 0.779, 0.42), (220.0, 364.0)),
             _line(246.4, 3.3, (0.78, 0.418, 0.42), (180.0, 396.0)),
             _line(243.9, 0.05, (0.76, -22.3, 0.39), (4.0, 330.0))]
    assert [on_layer(t) for t in found] == [True] * 6 + [False]
    assert [contrasted(t) for t in found[:6]] == [True] * 3 + [False] * 3
    table, why = combine_tables(found)
    assert why == "ok"
    assert abs(table.row0 - 243.9) < 0.1 and abs(table.thickness_px - 4.1) < 0.1
    # the sheet's grey is the layer's, not the collapsed fit's (which made every fit along
    # the table 'step_too_weak')
    assert abs(table.levels[1] - 0.21) < 0.01


def test_a_thin_sheet_line_seen_as_the_table_edge_still_places_the_layer():
    # a thin sheet under the blur: no band stands out, every line is the table's edge with
    # about the layer's thickness; they still place it, and none is dropped for it
    edge = (0.775, 0.772, 0.41)
    found = [_line(243.9 + d, 2.5 + dt, edge) for d, dt in ((0.0, 0.0), (0.02, 0.03),
                                                             (-0.03, 0.05), (0.01, -0.04))]
    table, _ = combine_tables(found)
    assert abs(table.row0 - 243.9) < 0.05 and abs(table.thickness_px - 2.5) < 0.06


def test_the_fold_side_and_foot_follow_the_fold_when_mirrored():
    # the shipped clip's layer comes in from the left; its band fits read the layer over the
    # whole width (the table's edge), which said nothing of the side. Mirrored left-right,
    # the side flips and the foot mirrors
    files = sorted(CLIP.glob("frame_*.png"))
    images = [cv2.imread(str(p), cv2.IMREAD_UNCHANGED) for p in files[:3]]
    table, _ = find_unfold_table(images)
    w = images[0].shape[1]
    side, foot = fold_foot(images[0], table)
    mirrored = dataclasses.replace(table, slope=-table.slope,
                                   row0=table.row0 + table.slope * (w - 1))
    m_side, m_foot = fold_foot(images[0][:, ::-1].copy(), mirrored)
    assert side == 1 and m_side == -1
    assert abs((w - 1 - m_foot) - foot) < 2.0
    # the foot is past the lift-off (the band's bottom is crossed a little after it), not
    # at the frame's far edge where the band fits ended
    assert foot < 0.5 * w
    frames = [Frame(i, f"f{i}", None, im, "ok", "", None) for i, im in enumerate(images)]
    fixed = with_fold_side(table, frames)
    assert free_side(fixed, w) == 1 and abs(default_liftoff(fixed, w) - foot) < 1.0


def test_a_last_frame_whose_end_is_still_in_the_air_gives_the_layer_line():
    """The table fit reads the layer's side from the loop's shape (a fold's bulb is its tall
    end); an unfolding sheet's end still in the air can put the tall end on the other side.
    The fit must then fall back to a side-blind layer, not give no table: this clip's last
    frame anchors its line (without it the line tilted 0.0015 and the tip RMS went 0.09 ->
    0.30 px)."""
    clip = CLIP.parent / "unfold_sim_l08mm"
    scene = load_scene(clip)
    image = cv2.imread(str(sorted(clip.glob("frame_*.png"))[-1]), cv2.IMREAD_UNCHANGED)
    table, why = find_unfold_table([image])
    assert table is not None, why
    # the renderer's table is level (imaging_tilt_deg 0) and its layer 2.5 px thick
    assert scene.meta["imaging_tilt_deg"] == 0.0
    assert abs(table.slope) < 0.002
    assert abs(table.thickness_px - scene.meta["imaging_thickness_px"]) < 0.15 * 2.5


def test_a_clip_line_is_not_pulled_by_frames_whose_fit_slid():
    """find_table refits a fit that slid to an impossible grey (the sub-blur trade of t
    against S) with the grey bounded; a clip must not: on a flying sheet's frame the rough
    thickness gating that refit is not the layer's, and its bounded line (t 1.7 px for a
    4 px layer, tilted) pulled the combined line (0.15 px scatter, tilted 0.2 px over the
    frame). The shipped clip's table is level; its line must come out level and tight."""
    from foldvision.track.layer import clip_table
    clip = CLIP.parent / "unfold_l22mm"
    files = sorted(clip.glob("frame_*.png"))
    frames = [Frame(index=i, name=f.name, path=f, image=cv2.imread(str(f), cv2.IMREAD_UNCHANGED),
                    status="ok", message="", timestamp_s=None) for i, f in enumerate(files)]
    table, why, _ = clip_table(frames)
    assert table is not None, why
    width = frames[0].image.shape[1]
    assert abs(table.slope) * width < 0.1
    assert table.rms_px < 0.1
    scene = load_scene(clip)
    assert abs(table.thickness_px - scene.sheet.thickness_m * 1e3 / scene.camera.mm_per_px) < 0.1
