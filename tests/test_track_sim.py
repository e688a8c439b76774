"""The tracker on the simulated unfolding's own drawing (today's renderer), where the tip is
the sheet's highest point: the case the shipped ``unfold_sim_*`` frames drew with the old
sub-pixel stub at the end (0.27 px beyond the truth) until they were regenerated."""
import numpy as np
import pytest

from foldvision.synth.imaging import Imaging
from foldvision.synth.simulated_motion import SimulatedUnfolding, SimulatedUnfoldFrames
from foldvision.track import find_unfold_table, locate_tip


@pytest.fixture(scope="module")
def frames():
    motion = SimulatedUnfolding(0.008, n_free=16, dt=1e-2)
    imaging = Imaging(size=(192, 320), mm_per_px=0.14, thickness_px=2.5, noise_pct=0.0,
                      full_well=0, exposure=0.5, baseline_frac=0.9)
    return SimulatedUnfoldFrames(motion, imaging, fps=1069.0, thickness_mm=None, n_sub=12)


def test_end_found_on_the_simulated_end_where_it_is_the_highest_point(frames):
    m = frames.motion
    # late in the flight, before the impact: the tip is the highest point of the sheet
    times = [t for t in np.linspace(0.85, 0.99, 15) * m.duration
             if np.argmax(m.shape(t)["y"]) == m.shape(t)["y"].size - 1]
    assert len(times) >= 3, "no frame with the tip as the sheet's highest point"
    table, why = find_unfold_table([frames.render(m.duration * 1.1)[0]])
    assert table is not None, why
    for t in times[:3]:
        img, row, _ = frames.render(t, rng=np.random.default_rng(0))
        th = m.shape(t)["theta"][-1]
        d = np.array([np.cos(th), -np.sin(th)])             # image rows grow downwards
        truth = np.array([row["tip_x_px"], row["tip_y_px"]])
        r = locate_tip(np.asarray(img), table, guess=truth + 0.7, direction=d, radius=8.0)
        assert r.ok, r.message
        e = np.array(r.xy) - truth
        # along the sheet (where the stub put the shipped clips' end 0.27 px out) and across
        assert abs(e @ d) < 0.06 and abs(e[0] * d[1] - e[1] * d[0]) < 0.06
