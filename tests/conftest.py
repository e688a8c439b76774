"""Fixtures shared by the test modules."""
import shutil

import pytest


@pytest.fixture
def scene_copy(clip, tmp_path):
    """A writable copy of the module's ``clip`` scene (each tracking module renders its own
    ``clip``; a test that damages frames or the scene works on this copy)."""
    dst = tmp_path / "clip"
    shutil.copytree(clip, dst)
    return dst


@pytest.fixture(scope="session")
def study_draw():
    """``study_draw(seed, index)``: frame ``index`` of the random study's draw with ``seed``
    (foldvision.bench.vision_study; pick seeds other than the study's 0), with its truth."""
    from foldvision.bench import vision_study as vs
    import numpy as np

    def rendered(seed: int, index: int):
        rng = np.random.default_rng(seed)
        k = 0
        while True:
            f = vs.render_case(vs.draw_case(rng))
            if f is None:
                continue
            if k == index:
                return f
            k += 1
    return rendered


@pytest.fixture
def trace_calls(monkeypatch):
    """Every ``centerline._trace`` call the test makes, as (crop, message, clipped sides)."""
    import foldvision.centerline as C
    calls = []
    real = C._trace

    def spy(gray, tab, roi, *a, **kw):
        out = real(gray, tab, roi, *a, **kw)
        calls.append((roi, out[1], out[2]))
        return out

    monkeypatch.setattr(C, "_trace", spy)
    return calls


@pytest.fixture(scope="session")
def loop_path():
    """``loop_path(gray, table)``: the traced loop ordered from its lift-off foot (the foot
    nearer the loop's extremes along the layer is the end's), the lift-off's direction (+1
    when the sheet rises towards +u) and the trace's height H."""
    from foldvision.centerline import trace_loop

    def ordered(g, table):
        trace, msg = trace_loop(g, table)
        assert trace is not None, msg
        xy, u = trace.xy, table.along(trace.xy)
        ext = (u.min(), u.max())
        if min(abs(u[-1] - e) for e in ext) > min(abs(u[0] - e) for e in ext):
            xy, u = xy[::-1], u[::-1]
        return xy, (1 if u[0] > u[-1] else -1), float(table.height(xy).max())
    return ordered


@pytest.fixture(scope="session")
def shadowed_fold():
    """``shadowed_fold(t_px, gap, depth, centre_dx, *, at, polarity, tilt, seed)``: a rendered
    fold (0.2 mm/px, l_eg 37.1 mm, noise 2%, blur 1 px) times a soft shadow's edge, the light
    falling by ``depth`` over ~80 px along x, centred ``centre_dx`` px from the truth's ``at``
    column (``"liftoff_x_px"`` or ``"tip_x_px"``), as the stress renderer's shadow multiplies
    the frame; with the truth's row."""
    import numpy as np
    from scipy.special import ndtr
    from foldvision.io import to_gray_float
    from foldvision.synth.fold_scenes import fold_for_gap, render_fold_frame
    from foldvision.synth.imaging import Imaging
    mpp, l_eg = 0.2, 37.1

    def rendered(t_px, gap, depth, centre_dx, *, at="liftoff_x_px", polarity="bright", tilt=1.0, seed=5):
        im = Imaging(size=(640, 1000), mm_per_px=mpp, thickness_px=t_px, polarity=polarity, tilt_deg=tilt,
                     noise_pct=2.0, psf_sigma_px=1.0, background=0.55 if polarity == "bright" else 0.78,
                     contrast=0.4, fibres=0, dust=0)
        img, row, _ = render_fold_frame(fold_for_gap(gap, t_px * mpp / l_eg), l_eg, im,
                                        thickness_mm=t_px * mpp, rng=seed)
        g = to_gray_float(img)
        x = np.arange(g.shape[1], dtype=float)
        g = g * (1.0 - depth * ndtr((x - (row[at] + centre_dx)) / 25.0))[None, :].astype(g.dtype)
        return g, row
    return rendered
