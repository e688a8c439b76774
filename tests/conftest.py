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
