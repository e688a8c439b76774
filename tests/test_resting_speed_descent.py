"""A resting end with a fibre lying on its resting stretch (resting_end reads the stretch on
the columns that continue the descent): exact heights of the theory's touch-down family."""
import numpy as np

from foldvision.onset import onset_height
from foldvision.resting_end import resting_end

T, BLUR = 1.0, 1.0
U_TD, U_TIP = 300.0, 330.0             # touch-down and tip: a dead length of 30 px
LAM, KAPPA = 60.0, 1.1                 # the theory's delta_+ touch-down: kappa 1.10, nu 0


def heights(u):
    """The sheet's centre above the layer's centreline: the touch-down member before U_TD
    (rising away from the tip), resting at T after it."""
    x = np.clip(U_TD - u, 0, None)
    return T + onset_height(x, LAM, KAPPA, 0.0, kind="touchdown")


def _end(with_fibre: bool, descent_known: bool):
    rng = np.random.default_rng(4)
    ut = np.arange(200.0, U_TIP, 1.0)
    vt = heights(ut) + 0.03 * rng.standard_normal(ut.size)
    descent = np.ones(ut.size, bool)
    if with_fibre:
        # a fibre across the resting stretch: a band 3 px up over 14 columns near the tip,
        # which the descent's check (no column above the lowest before it) leaves out
        on = (ut >= 312) & (ut < 326)
        vt[on] += 3.0
        descent[on] = False
    # the trace: the loop's top down to where the columns take over
    u = np.linspace(120.0, 199.0, 80)
    v = heights(u)
    return resting_end(ut, vt, u, v, tip_dir=1, t=T, u_tip=U_TIP, tip_err=0.3, H_trace=200.0,
                       blur=BLUR, descent=descent if descent_known else None)


def test_resting_end_found_on_clean_columns():
    rest = _end(with_fibre=False, descent_known=True)
    assert rest.dead_length > 0
    assert abs(rest.dead_length - (U_TIP - U_TD)) < 3 * rest.touch_err


def test_fibre_on_the_resting_stretch_does_not_hide_the_dead_length():
    rest = _end(with_fibre=True, descent_known=True)
    assert rest.dead_length > 0, rest.message
    assert abs(rest.dead_length - (U_TIP - U_TD)) < 3 * rest.touch_err
