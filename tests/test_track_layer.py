"""The clip's lower-layer line must not be pulled by frames where the fold's end still lies
on the layer (two layers seen as one, twice as thick and half a layer high)."""
from pathlib import Path

import cv2
import numpy as np

from foldvision.scene import load_scene
from foldvision.track.layer import find_unfold_table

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
