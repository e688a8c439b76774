"""A sheet at rest on the table must stay there: noise in the empty air just above its end is
not a bounce. On the shipped clip ``sample_frames/unfold_l08mm``, whose sheet comes to rest
at frame 59 and never lifts again (restitution 0), the tracker must keep every frame after it on the
table, at the truth.
"""
from pathlib import Path

import numpy as np
import pandas as pd

from foldvision.io import open_frames
from foldvision.scene import load_scene
from foldvision.track import MEASURED, track_tip

CLIP = Path(__file__).resolve().parents[1] / "sample_frames" / "unfold_l08mm"


def test_a_sheet_at_rest_is_not_taken_for_lifted_by_a_noise_step():
    scene = load_scene(CLIP)
    truth = pd.read_csv(CLIP / "truth.csv")
    df = track_tip(open_frames(CLIP, scene.frames, fps=scene.camera.fps))
    rest = truth.progress.to_numpy() >= 1.0
    assert rest[59:].all() and not rest[:59].any()
    e = np.hypot(df.x_px - truth.tip_x_px, df.y_px - truth.tip_y_px)
    assert df.status.isin(MEASURED).all()
    # frame 61 was read 2.4 px lifted (a 0.2 px wide step of 4% of the sheet's level)
    assert (df.search[60:] == "flat").all(), df[60:]
    assert e.max() < 0.3, e.idxmax()
