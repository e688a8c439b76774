"""bench.slow_frames: a stage's time is its one function's cumulative time per kernel call."""
import pytest

from foldvision.bench.slow_frames import STAGES, stage_ms


class _Stats:
    def __init__(self, stats):
        self.stats = stats


def test_stage_time_is_the_named_function_cumulative_time_per_call():
    st = _Stats({
        ("/x/foldvision/centerline.py", 299, "trace_loop"): (2, 2, 0.001, 0.030, {}),
        ("/x/foldvision/contacts.py", 399, "fit_onset"): (2, 2, 0.002, 0.008, {}),
        ("/x/foldvision/stack/side.py", 10, "fit_onset"): (2, 2, 0.5, 0.5, {}),   # not contacts.py
        ("/x/foldvision/other.py", 1, "trace_loop"): (1, 1, 9.0, 9.0, {}),        # another module
        ("/x/foldvision/band_contacts.py", 1, "fit_onset"): (1, 1, 9.0, 9.0, {}),  # a name ending alike
    })
    ms = stage_ms(st, calls=2)
    assert set(ms) == set(STAGES)
    assert ms["trace"] == pytest.approx(15.0)          # 30 ms over 2 calls
    assert ms["fit_onset"] == pytest.approx(4.0)
    assert ms["small_lm"] == 0.0
