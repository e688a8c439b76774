"""A band lift-off read at one level under a shadow's penumbra: the crossings move with the
light's change along the edge, and the contact's stated sigma must carry that shift; in
even light it must add (almost) nothing."""
import numpy as np

from foldvision.band_onset import band_liftoff
from foldvision.segment import find_table


def _liftoff(g, loop_path):
    table = find_table(g)[0]
    xy, direction, H = loop_path(g, table)
    on, lift_table = band_liftoff(g, table, xy, direction, H)
    assert on.success, on.message
    return on, lift_table


def test_lift_off_under_a_penumbra_lands_within_two_stated_sigma(shadowed_fold, loop_path):
    # (the penumbra over the flat layer a few tens of px past the contact: the crossings
    # there sink with the light, the one level read at the trace does not)
    for t_px, dx in ((12.0, 30.0), (20.0, 60.0)):
        g, row = shadowed_fold(t_px, 1.6, 0.2, dx)
        on, lift_table = _liftoff(g, loop_path)
        err = on.u0 - lift_table.along(np.array([row["liftoff_x_px"], row["liftoff_y_px"]]))
        assert abs(err) <= 2.0 * on.u0_err, (t_px, dx, err, on.u0_err)


def test_even_light_adds_little_to_the_lift_off_sigma(shadowed_fold, loop_path):
    g, row = shadowed_fold(20.0, 1.6, 0.0, 0.0)
    on, lift_table = _liftoff(g, loop_path)
    shaded, _ = _liftoff(shadowed_fold(20.0, 1.6, 0.2, 60.0)[0], loop_path)
    # the same frame in even light states a fraction of the shaded frame's sigma: the
    # level term is the shadow's, not a blanket inflation
    assert on.u0_err < 0.25 * shaded.u0_err
    err = on.u0 - lift_table.along(np.array([row["liftoff_x_px"], row["liftoff_y_px"]]))
    assert abs(err) <= 2.0 * on.u0_err
