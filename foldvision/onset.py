"""The sheet near a free contact: the local heavy elastica, fitted to measured heights.

Where a sheet leaves a flat layer it does so tangentially and with zero curvature (no
moment at a free contact). From there on it obeys the heavy-elastica equation with the
internal force ``N = (N_x, N_y)`` it carries, its vertical part growing by the weight:

    B theta'' = -N_y cos(theta) + N_x sin(theta),   N_y(s) = N_0 + w g s,
    theta(0) = theta'(0) = 0.

With ``p = -N_0 / B > 0`` (the sheet is pulled up), ``lambda = p^(-1/2)`` as the unit of
length and ``sigma = s / lambda``, this is a two-parameter family of shapes:

    theta'' = (1 - kappa sigma) cos(theta) + nu sin(theta),
    kappa = lambda^3 / l_eg^3  (gravity),   nu = N_x lambda^2 / B  (axial force).

Its series is v(x) = x^3 / 6 - kappa x^4 / 24 + nu x^5 / 120 + ... in units of lambda, the
``a4 = -1 / (24 l_eg^3)`` of the brief; but a power series in the *along-table* coordinate
converges slowly (x lags s by s^5 / 40 and the x^7 terms carry 1 px at half an l_eg), and
truncated at x^5 it puts the contact 1-10 px off on exact theory shapes (measured in
``tests/test_onset.py``). So the family is integrated exactly (RK4 on a table of
(kappa, nu), interpolated), and the fit adjusts the contact u0, the scale lambda, kappa
and nu. Nothing of the far boundary conditions enters: this is the mechanics that holds
near the contact, not the global fold solution (``DESIGN.md``, "Beware circularity").
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.optimize import least_squares

from .fit.small_lm import small_lm

#: tables of the local family: sigma step, range, and the (kappa, nu) grid
_H = 0.01
_SIGMA_MAX = 3.0
_KAPPA = np.linspace(0.0, 1.0, 51)
_NU = np.linspace(-0.6, 0.6, 25)
#: the touch-down's table: the same family and step, gravity's share up to 2.5 (see
#: fit_elastica_touchdown: there kappa = (w g l_eg / R)^(3/2) with R the touch-down's
#: reaction, 1.10 for the theory's delta_+ loop, past the lift-off table's 1)
_KAPPA_TOUCHDOWN = np.linspace(0.0, 2.5, 126)
_GRIDS = {"liftoff": _KAPPA, "touchdown": _KAPPA_TOUCHDOWN}
#: Prior width on nu = N_x lambda^2 / B. The axial force and gravity enter the shape only
#: at x^4 and x^5 and trade off over a short window; unconstrained, nu runs to any bound on
#: real frames. For a fold, N_x is the friction at the free end (at most mu times the end's
#: small reaction) while -N_0 carries the weight of the whole loop: |nu| < 0.03 over the
#: theory's family (measured in tests/test_onset.py), so 0.05 is a loose constraint. The
#: lift-off centres it where a fold's statics put nu (nu_fold_mean), the touch-down on 0.
NU_SIGMA = 0.05
#: least-squares solvers of the onset fit (see fit_elastica_onset)
ONSET_SOLVERS = ("lm", "trf")
#: beyond this tangent angle the along-table coordinate stops being a good abscissa
THETA_MAX = 1.3
#: the LM of the onset fits ("lm") also stops once an undamped step would move the
#: parameters by less than this share of their standard errors (small_lm's sigma_tol, as
#: the band fits do: band_onset.SIGMA_TOL): the contact is then within 0.1 sigma of the
#: minimum, which adds 0.5% to its error in quadrature, where ftol (1e-8 of the cost) ran on
#: for 1-9 more evaluations, ~0.1 ms each, of steps far below the data's precision
ONSET_SIGMA_TOL = 0.02


@lru_cache(maxsize=2)
def _family(kind: str = "liftoff") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """X, Y and the slope dY/dX = tan(theta) at every sigma node, for every (kappa, nu) on the
    grid of ``kind`` ("liftoff" or "touchdown", _GRIDS): arrays (n_kappa, n_nu, n_sigma).

    Past THETA_MAX the curve is continued straight (it is never used there: the fit
    window stops below that angle, and a monotone X keeps interpolation defined)."""
    kappas = _GRIDS[kind]
    k, nu = np.meshgrid(kappas, _NU, indexing="ij")
    k, nu = k.ravel(), nu.ravel()
    n = int(round(_SIGMA_MAX / _H)) + 1
    # classical RK4, fixed step (error ~1e-10 at h = 0.01) on (theta, theta', X, Y): each
    # stage's cos and sin serve both theta'' and (X', Y'), computed once (this table is the
    # first frame's one-off cost)
    th, w = np.zeros(k.size), np.zeros(k.size)
    X, Y = np.zeros((n, k.size)), np.zeros((n, k.size))
    TH = np.zeros((n, k.size))
    h = _H
    for i in range(1, n):
        s0 = (i - 1) * h
        c1, s1 = np.cos(th), np.sin(th)
        a1 = (1.0 - k * s0) * c1 + nu * s1
        t2 = th + 0.5 * h * w
        w2 = w + 0.5 * h * a1
        c2, s2 = np.cos(t2), np.sin(t2)
        a2 = (1.0 - k * (s0 + 0.5 * h)) * c2 + nu * s2
        t3 = th + 0.5 * h * w2
        w3 = w + 0.5 * h * a2
        c3, s3 = np.cos(t3), np.sin(t3)
        a3 = (1.0 - k * (s0 + 0.5 * h)) * c3 + nu * s3
        t4 = th + h * w3
        w4 = w + h * a3
        c4, s4 = np.cos(t4), np.sin(t4)
        a4 = (1.0 - k * (s0 + h)) * c4 + nu * s4
        th = th + h / 6.0 * (w + 2 * w2 + 2 * w3 + w4)
        w = w + h / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)
        X[i] = X[i - 1] + h / 6.0 * (c1 + 2 * c2 + 2 * c3 + c4)
        Y[i] = Y[i - 1] + h / 6.0 * (s1 + 2 * s2 + 2 * s3 + s4)
        TH[i] = th
    th = TH
    # straight continuation past THETA_MAX, all members at once
    bad = np.abs(th) > THETA_MAX
    has = bad.any(axis=0)
    i0 = np.where(has, np.argmax(bad, axis=0), n)                 # first node past the angle
    rows = np.arange(n)[:, None]
    past = rows >= i0[None, :]
    last = np.clip(i0 - 1, 0, n - 1)
    cols = np.arange(k.size)
    ds = (rows - i0[None, :] + 1) * _H
    th_l = th[last, cols]
    X = np.where(past, X[last, cols] + ds * np.cos(th_l), X)
    Y = np.where(past, Y[last, cols] + ds * np.sin(th_l), Y)
    th = np.where(past, th_l, th)
    shape = (len(kappas), len(_NU), n)
    return X.T.reshape(shape), Y.T.reshape(shape), np.tan(th).T.reshape(shape)


@lru_cache(maxsize=2)
def _stacked(kind: str = "liftoff") -> np.ndarray:
    """The three tables as one array (n_kappa, n_nu, 3, n_sigma), for one gather per call."""
    return np.ascontiguousarray(np.stack(_family(kind), axis=2))


def prepare_tables() -> None:
    """Build both families' tables now (~0.1-0.3 s each, once per process) rather than in the
    first frame that needs each: benches time frames, not this one-off set-up."""
    for kind in _GRIDS:
        _stacked(kind)


def local_shape(kappa: float, nu: float, kind: str = "liftoff") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The family member (kappa, nu) in units of lambda at the sigma nodes: X, Y and dY/dX,
    bilinear in (kappa, nu): the shape is nearly linear in both, errors ~1e-8 lambda on the
    grid's nodes and up to ~1e-5 lambda between them (1e-3 px at lambda ~ 100 px)."""
    c, a, b = _cell(kappa, nu, kind)                          # (2, 2, 3, n_sigma)
    out = ((1 - a) * (1 - b)) * c[0, 0] + (a * (1 - b)) * c[1, 0] + ((1 - a) * b) * c[0, 1] + (a * b) * c[1, 1]
    return out[0], out[1], out[2]


def _cell(kappa: float, nu: float, kind: str = "liftoff"):
    """The (kappa, nu) cell of the tables and the bilinear weights within it."""
    kappas = _GRIDS[kind]
    fk = min(max((kappa - kappas[0]) / (kappas[1] - kappas[0]), 0.0), len(kappas) - 1.000001)
    fn = min(max((nu - _NU[0]) / (_NU[1] - _NU[0]), 0.0), len(_NU) - 1.000001)
    i, j = int(fk), int(fn)
    return _stacked(kind)[i:i + 2, j:j + 2], fk - i, fn - j


#: rows of the (value, d/dkappa, d/dnu) x (X, Y, slope) nodes the partials read: X, Y, slope,
#: dX and dY in kappa, dX and dY in nu
_PARTIAL_ROWS = np.array([0, 1, 2, 3, 4, 6, 7])


def _height_slope_partials(x, lam, kappa, nu, kind="liftoff"):
    """Height (px), its slope in x, and its derivatives in kappa and nu at fixed x, in one
    pass over the tables: the Jacobian's columns without the two extra table evaluations
    of forward differences.

    Moving a parameter moves the curve's nodes (dX, dY per unit parameter, exact for the
    bilinear interpolant); at a fixed abscissa the height changes by dY - (dY/dX) dX.
    The same numbers as :func:`onset_height` and its slope, with the arithmetic grouped
    into few numpy calls (their overhead, not the ~100 points, is what the fit pays)."""
    c, a, b = _cell(kappa, nu, kind)                               # (2, 2, 3, n_sigma)
    wts = np.array([[[(1 - a) * (1 - b), (1 - a) * b], [a * (1 - b), a * b]],
                    [[-(1 - b), -b], [1 - b, b]],
                    [[-(1 - a), 1 - a], [-a, a]]])
    wts[1] /= _GRIDS[kind][1] - _GRIDS[kind][0]
    wts[2] /= _NU[1] - _NU[0]
    # value, d/dkappa, d/dnu of the nodes (X, Y, slope): (3, 3, n_sigma)
    nodes = np.einsum("pij,ijkn->pkn", wts, c)
    xs = nodes[0, 0]
    x = np.asarray(x, float)
    # (np.maximum and np.minimum are what np.clip computes: ~2 us a call on these ~100
    # points against np.clip's ~5, paid at every evaluation of the fit)
    q = np.maximum(x, 0) / lam
    i = np.minimum(np.maximum(np.searchsorted(xs, q) - 1, 0), len(xs) - 2)
    # both ends of each interval for X, Y, slope and the dX, dY of both parameters
    tab = nodes.reshape(9, -1)[_PARTIAL_ROWS]
    lo, hi = tab[:, i], tab[:, i + 1]
    h = hi[0] - lo[0]
    t = (q - lo[0]) / h
    y0, y1, m0, m1 = lo[1], hi[1], lo[2] * h, hi[2] * h
    c2 = 3 * (y1 - y0) - 2 * m0 - m1
    c3 = 2 * (y0 - y1) + m0 + m1
    y = y0 + t * (m0 + t * (c2 + t * c3))
    dy = (m0 + t * (2 * c2 + 3 * t * c3)) / h
    d = lo[3:] + t * (hi[3:] - lo[3:])                             # dX_k, dY_k, dX_n, dY_n
    past = x > 0
    return (np.where(past, lam * y, 0.0), np.where(past, dy, 0.0),
            np.where(past, lam * (d[1] - dy * d[0]), 0.0), np.where(past, lam * (d[3] - dy * d[2]), 0.0))


def onset_height(x: np.ndarray, lam: float, kappa: float, nu: float,
                 kind: str = "liftoff") -> np.ndarray:
    """Height above the layer at distance ``x >= 0`` past the contact (px), 0 before it.

    Cubic Hermite in X between the sigma nodes, with the tabulated slopes (linear
    interpolation would leave ~h^2/8 Y'' ~ 1e-3 px at a 1 px node spacing)."""
    return _height_and_slope(x, lam, kappa, nu, kind)[0]


def _hermite(xs, ys, ms, x, lam):
    """The cubic Hermite interpolant of (xs, ys, slopes ms) at x / lam, its slope, and the
    interval index and local coordinate of each point (for derivatives at fixed x)."""
    q = np.clip(x, 0, None) / lam
    i = np.clip(np.searchsorted(xs, q) - 1, 0, len(xs) - 2)
    h = xs[i + 1] - xs[i]
    t = (q - xs[i]) / h
    t2, t3 = t * t, t * t * t
    y = ((2 * t3 - 3 * t2 + 1) * ys[i] + (t3 - 2 * t2 + t) * h * ms[i]
         + (-2 * t3 + 3 * t2) * ys[i + 1] + (t3 - t2) * h * ms[i + 1])
    dy = ((6 * t2 - 6 * t) * ys[i] + (3 * t2 - 4 * t + 1) * h * ms[i]
          + (-6 * t2 + 6 * t) * ys[i + 1] + (3 * t2 - 2 * t) * h * ms[i + 1]) / h
    return y, dy, i, t


def _height_and_slope(x, lam, kappa, nu, kind="liftoff"):
    """onset_height and its derivative in x (the Hermite interpolant's own)."""
    xs, ys, ms = local_shape(kappa, nu, kind)
    x = np.asarray(x, float)
    y, dy, _, _ = _hermite(xs, ys, ms, x, lam)
    past = x > 0
    return np.where(past, lam * y, 0.0), np.where(past, dy, 0.0)


@dataclass(frozen=True)
class ElasticaOnset:
    """A contact located with the local heavy elastica (see the module docstring)."""

    success: bool
    status: int          # 0 ok; 1 the fit did not converge; 2 too few points; 3 at a bound;
                         # 4 stopped by the caller's test (ABANDONED)
    message: str
    u0: float            # contact position along the table, px
    u0_err: float        # one sigma, from the fit's covariance
    direction: int       # +1: the sheet rises towards +u
    lam: float           # length scale lambda = (-N_0 / B)^(-1/2), px
    kappa: float         # lambda^3 / l_eg^3
    nu: float            # N_x lambda^2 / B
    offset: float        # the layer's level near the contact, relative to the table line
    rms: float           # residual rms, px
    n: int
    offset_gain: float = float("nan")   # |d u0 / d layer level|: px of contact per px of height
    kind: str = "liftoff"                # which contact's table ("liftoff", "touchdown")
    #: the contact's shift (px) when the layer's level is moved by -sigma and +sigma and the
    #: onset refitted (:func:`level_shifts`); NaN until measured
    level_shift: tuple = (float("nan"), float("nan"))

    @property
    def l_eg_px(self) -> float:
        """l_eg implied by the local gravity term (noisy: kappa is a small correction)."""
        return self.lam / np.cbrt(self.kappa) if self.kappa > 0 else float("inf")

    def height(self, u: np.ndarray) -> np.ndarray:
        return onset_height(self.direction * (np.asarray(u, float) - self.u0),
                            self.lam, self.kappa, self.nu, self.kind)


def fit_elastica_onset(u: np.ndarray, v: np.ndarray, direction: int, *,
                       u0_guess: float, lam_guess: float, l_eg_px: float | None = None,
                       free_offset: bool = False, weights: np.ndarray | None = None,
                       nu_sigma: float | None = NU_SIGMA,
                       free_length: float | None = None, solver: str = "lm",
                       start: ElasticaOnset | None = None, nu_mean: float = 0.0) -> ElasticaOnset:
    """Fit the local heavy elastica to heights ``v`` (px, above the layer's centreline) at
    positions ``u`` along the table; the sheet rises towards ``direction * u``.

    Points before the contact count as the flat layer (height ``offset``). With ``l_eg_px``
    the gravity term is tied to the scale (kappa = (lambda / l_eg)^3); otherwise kappa is
    fitted. ``weights`` are inverse standard deviations per point (px^-1): they set how
    much the priors below count against the data, so give them in earnest. ``nu_sigma`` is the
    width of a Gaussian prior on nu (None: unconstrained), see NU_SIGMA. ``free_length``
    (px, the loop's length from this contact to the far end) constrains a fitted kappa by
    the loop's statics (:func:`kappa_from_statics`, evaluated at the current lambda).
    ``solver``: "lm", a small bounded Levenberg-Marquardt (:mod:`foldvision.fit.small_lm`,
    the default: same fits, a fraction of the time), or "trf", scipy's least_squares.
    ``start``: a previous fit of the same points to start from (its u0, lambda, nu, kappa;
    the bounds and scales still come from ``lam_guess``): a refit of slightly moved heights
    (:func:`level_refits`) then converges in a few steps.
    """
    return _fit_local(u, v, direction, u0_guess=u0_guess, lam_guess=lam_guess, l_eg_px=l_eg_px,
                      free_offset=free_offset, weights=weights, nu_sigma=nu_sigma,
                      free_length=free_length, solver=solver, kind="liftoff", kappa_guess=0.15,
                      start=start, nu_mean=nu_mean)


def fit_elastica_touchdown(u: np.ndarray, v: np.ndarray, direction: int, *,
                           u0_guess: float, lam_guess: float, l_eg_px: float | None = None,
                           free_offset: bool = False, weights: np.ndarray | None = None,
                           nu_sigma: float | None = NU_SIGMA, solver: str = "lm",
                           abandon=None, offset_prior: tuple[float, float] | None = None,
                           start: ElasticaOnset | None = None) -> ElasticaOnset:
    """Locate where a resting end's sheet comes down onto the layer (past delta_+): the same
    local heavy elastica, fitted from the touch-down into the loop (``direction``: the sheet
    rises towards ``direction * u`` from it, away from the tip).

    Why the same family. Past the touch-down the end rests flat: no moment there, so no
    curvature at the touch-down (theta = theta' = 0, as at a lift-off). Read with the arc
    length s running from the touch-down into the loop, and N the force the part beyond s
    exerts on the part before it, each element's balance is N' = w g y_hat and
    B theta'' = -N_y cos theta + N_x sin theta: reversing the arc length flips N and the
    direction of travel together, so the equation, and with it
    theta'' = (1 - kappa sigma) cos theta + nu sin theta, is the lift-off's. What differs
    is what the parameters carry. The resting stretch holds no shear (no moment gradient),
    so N_0 = -R, with R >= 0 the layer's point reaction at the touch-down: lambda =
    (B / R)^(1/2) and kappa = lambda^3 / l_eg^3 = (w g l_eg / R)^(3/2), large where the
    touch-down carries little of the loop's weight (the lift-off carries most of it, its
    kappa ~0.1); nu = N_x lambda^2 / B with N_x the friction the resting stretch passes on
    (0 for the theory's delta_+ loop: nothing past it pulls). The theory's loop past delta_+
    is the delta_+ loop, whose touch-down has R = 0.94 w g l_eg: kappa = 1.10, nu = 0
    (tests/test_touchdown.py), hence the wider kappa table (_KAPPA_TOUCHDOWN, 0-2.5;
    R down to 0.54 w g l_eg). There is no loop-length prior on kappa here: the touch-down's
    share of the weight is not the lift-off's. Same fields, statuses and uncertainty as
    :func:`fit_elastica_onset` (``kind == "touchdown"``).

    ``abandon(u0, u0_err)`` (None: not used): a test of each accepted iterate, its contact
    and that contact's sigma as the fit would state them were it to stop there; where it
    holds the fit stops with status 4 (ABANDONED) and that iterate's u0 and u0_err, the other
    fields NaN. The test must not hold at a sigma where it fails at a smaller one: it is
    asked at sigma 0 first, which spares the covariance where it fails there (at every
    iterate of a fit that ends accepted). For a caller that would reject the converged
    contact by the same test (a resting end's touch-down lying beyond 3 sigma past the tip:
    the fit had walked 19-30 evaluations on, 4-6 ms, to a contact 230-265 px past it).
    ``offset_prior`` (mean, sigma): what is known of the free offset (the resting stretch's
    level: resting_end.BASE_PRIOR_PX); ``start``: a successful fit whose parameters start
    this one (a refit of the same heights with the prior added).
    """
    return _fit_local(u, v, direction, u0_guess=u0_guess, lam_guess=lam_guess, l_eg_px=l_eg_px,
                      free_offset=free_offset, weights=weights, nu_sigma=nu_sigma,
                      free_length=None, solver=solver, kind="touchdown", kappa_guess=1.0,
                      abandon=abandon, offset_prior=offset_prior, start=start)


def _fit_local(u, v, direction, *, u0_guess, lam_guess, l_eg_px, free_offset, weights, nu_sigma,
               free_length, solver, kind, kappa_guess, start=None, nu_mean=0.0,
               abandon=None, offset_prior=None) -> ElasticaOnset:
    """The fit of :func:`fit_elastica_onset` on the table of ``kind``; ``offset_prior``
    (mean, sigma) of the free offset, where there is one (None: the offset is free)."""
    prior_off = offset_prior if (free_offset and offset_prior is not None) else None
    if solver not in ONSET_SOLVERS:
        raise ValueError(f"solver must be one of {ONSET_SOLVERS}, got {solver!r}")
    u, v = np.asarray(u, float), np.asarray(v, float)
    w = np.ones_like(v) if weights is None else np.asarray(weights, float)
    npar = 3 + (l_eg_px is None) + free_offset
    if u.size < npar + 3:
        return _failed(2, f"too few points for the {kind} fit ({u.size})", direction, kind)

    def unpack(p):
        u0, lam, nu = p[0], p[1], p[2]
        kappa = p[3] if l_eg_px is None else (lam / l_eg_px) ** 3
        off = p[-1] if free_offset else 0.0
        return u0, lam, kappa, nu, off

    # the solver asks for the Jacobian at the point whose residuals it has just accepted:
    # one pass over the tables gives both (the model's cost is numpy's per-call overhead
    # on ~100 points, not arithmetic)
    last = {}

    def model(p):
        key = tuple(p)
        if last.get("key") != key:
            u0, lam, kappa, nu, off = unpack(p)
            x = direction * (u - u0)
            last.update(key=key, x=x, parts=_height_slope_partials(x, lam, kappa, nu, kind))
        return last["x"], last["parts"]

    def resid(p):
        u0, lam, kappa, nu, off = unpack(p)
        r = w * (v - off - model(p)[1][0])
        extra = [(nu - nu_mean) / nu_sigma] if nu_sigma else []
        if free_length is not None and l_eg_px is None:
            mean, sd = kappa_from_statics(lam, free_length)
            extra.append((kappa - mean) / sd)
        if prior_off is not None:
            extra.append((off - prior_off[0]) / prior_off[1])
        return np.concatenate((r, extra)) if extra else r

    def jac(p):
        # analytic in u0 and lambda (v = lambda H(x / lambda)); kappa and nu from the
        # tables' node displacements (:func:`_height_slope_partials`)
        u0, lam, kappa, nu, off = unpack(p)
        x, (vm, slope, dv_dk, dv_dn) = model(p)
        dv_dl = (vm - x * slope) / lam
        if l_eg_px is not None:
            dv_dl = dv_dl + dv_dk * 3 * lam**2 / l_eg_px**3
        cols = [-direction * slope, dv_dl, dv_dn] + ([dv_dk] if l_eg_px is None else [])
        J = -w[:, None] * np.stack(cols, 1)
        if free_offset:
            J = np.hstack([J, -w[:, None]])
        rows = []
        if nu_sigma:
            r_ = np.zeros(J.shape[1])
            r_[2] = 1.0 / nu_sigma
            rows.append(r_)
        if free_length is not None and l_eg_px is None:
            mean, sd = kappa_from_statics(lam, free_length)
            r_ = np.zeros(J.shape[1])
            r_[1], r_[3] = -kappa / (lam * sd), 1.0 / sd
            rows.append(r_)
        if prior_off is not None:
            r_ = np.zeros(J.shape[1])
            r_[-1] = 1.0 / prior_off[1]
            rows.append(r_)
        J = np.vstack([J] + rows) if rows else J
        if abandon is not None and abandon(u0, 0.0):
            # the iterate's contact's sigma, computed as for the result (below), only where
            # the test could hold (it is asked at sigma 0 first: see fit_elastica_touchdown)
            r = w * (v - off - vm)
            err = _u0_sigma(J, float(r @ r) / max(u.size - npar, 1))
            if abandon(u0, err):
                raise _Abandoned(u0, err)
        return J

    kappas = _GRIDS[kind]
    p0 = [u0_guess, lam_guess, nu_mean] + ([kappa_guess] if l_eg_px is None else []) + ([0.0] if free_offset else [])
    if start is not None and start.success:
        p0 = [start.u0, start.lam, start.nu] + ([start.kappa] if l_eg_px is None else []) + (
            [start.offset] if free_offset else [])
    lo = [-np.inf, 0.05 * lam_guess, _NU[0]] + ([kappas[0]] if l_eg_px is None else []) + ([-np.inf] if free_offset else [])
    hi = [np.inf, 20 * lam_guess, _NU[-1]] + ([kappas[-1]] if l_eg_px is None else []) + ([np.inf] if free_offset else [])
    p0 = np.clip(p0, np.array(lo) + 1e-9, np.array(hi) - 1e-9)
    x_scale = [1.0, lam_guess, 0.1] + ([0.1] if l_eg_px is None else []) + ([0.1] if free_offset else [])
    try:
        if solver == "lm":
            res = small_lm(resid, jac, p0, bounds=(lo, hi), x_scale=x_scale, max_nfev=200,
                           sigma_tol=ONSET_SIGMA_TOL)
        else:
            res = least_squares(resid, p0, jac=jac, bounds=(lo, hi), x_scale=x_scale, max_nfev=200)
    except ValueError as exc:
        return _failed(1, f"{kind} fit failed: {exc}", direction, kind)
    except _Abandoned as ab:
        nan = float("nan")
        return ElasticaOnset(False, ABANDONED, "abandoned: the caller's test held at an iterate",
                             float(ab.u0), float(ab.u0_err), direction, nan, nan, nan, nan, nan,
                             int(u.size), kind=kind)
    u0, lam, kappa, nu, off = unpack(res.x)
    r = res.fun[: u.size]
    dof = max(u.size - npar, 1)
    s2 = float(r @ r) / dof
    J = res.jac
    try:
        JtJ_inv = np.linalg.inv(J.T @ J)
        err = float(np.sqrt(JtJ_inv[0, 0] * s2))
        # how far u0 moves per px of error in the layer's level (all heights shifted):
        # the linearised least-squares response to the residual vector w * 1
        dres = np.zeros(J.shape[0])
        dres[: u.size] = w
        offset_gain = float(abs((JtJ_inv @ (J.T @ dres))[0]))
    except np.linalg.LinAlgError:
        err, offset_gain = float("inf"), float("inf")
    # (np.isclose with rtol=0, without its wrapping: an infinite bound is never close)
    at_bound = bool(np.any((np.abs(res.x[1:] - np.array(lo)[1:]) <= 1e-6) |
                           (np.abs(res.x[1:] - np.array(hi)[1:]) <= 1e-6)))
    status = 0 if res.success and not at_bound else (3 if at_bound else 1)
    msg = "ok" if status == 0 else ("a shape parameter ran to its bound" if at_bound else res.message)
    rms = float(np.sqrt(np.mean((r / w) ** 2)))
    return ElasticaOnset(success=status == 0, status=status, message=msg, u0=float(u0), u0_err=err,
                         direction=direction, lam=float(lam), kappa=float(kappa), nu=float(nu),
                         offset=float(off), rms=rms, n=int(u.size), offset_gain=offset_gain, kind=kind)


def level_shifts(u: np.ndarray, v: np.ndarray, direction: int, on: ElasticaOnset, level_sigma: float,
                 **fit_options) -> tuple[float, float]:
    """How far the contact of ``on`` moves when the layer's level is moved by -level_sigma and
    +level_sigma (px; heights above it then v + sigma and v - sigma) and the onset refitted
    from ``on`` (``fit_options``: those of the first fit, without ``start``).

    Why refit rather than ``offset_gain * sigma``: a level that sits above the sheet's lowest
    heights, or one that pushes a shape parameter to its bound, moves the contact by more
    than the linearised response says, and the refit sees that (on the theory's exact rises
    the two agree to 3% out to 1 px and 15% out to 3 px: tests/test_onset.py). NaN where a refit fails."""
    if not (on.success and np.isfinite(level_sigma) and level_sigma > 0):
        return float("nan"), float("nan")
    u, v = np.asarray(u, float), np.asarray(v, float)
    out = []
    for dv in (-level_sigma, level_sigma):
        r = fit_elastica_onset(u, v - dv, direction, start=on, **fit_options)
        out.append(float(r.u0 - on.u0) if np.isfinite(r.u0) else float("nan"))
    return out[0], out[1]


#: the end's reaction as a fraction of the free loop's weight: 0 at the flip (delta_-) and
#: ~0.2 at delta_+ over the theory's fold family (tests/test_onset.py checks the bounds)
END_REACTION_FRACTION = (0.12, 0.1)


#: the end's friction's share of nu = N_x lambda^2 / B, the centre of the lift-off's prior.
#: The free loop's first integral (foldvision.band_prior) gives at its end, on the lower
#: layer at angle theta_1 and height e, N_x (1 - cos theta_1) = R sin theta_1 - w g e. A
#: fold's end arrives turned over, theta_1 in (pi, 3 pi / 2), so sin theta_1 < 0: both the
#: reaction R >= 0 and the end's height push N_x, and nu, one way (negative), never the
#: other. The reaction's part, nu_R = R cot(theta_1 / 2) lambda^2 / B, vanishes at both
#: ends of the fold family (R = 0 at delta_-, theta_1 = pi at delta_+) and reaches -0.031 in
#: between (gap ~1.8 l_eg; tests/test_thin_liftoff_prior.py): the prior is centred on the
#: middle of that range, its width NU_SIGMA unchanged. Centred on 0, it pulled the fitted nu
#: up (on the theory's exact rises, fitted with the kernel's own points and weights, the
#: contact came out 0.10 px early, median; 0.00 px without the prior) and the lift-off of
#: rendered frames leaned early on every thickness (median -0.12 px on the true table line)
NU_FRICTION_MEAN = -0.0155


def nu_fold_mean(half_thickness: float, free_length: float,
                 end_reaction_fraction: float = END_REACTION_FRACTION[0]) -> float:
    """The centre of the prior on nu for a fold's lift-off: the end's friction part
    (NU_FRICTION_MEAN) plus its height's, -h / (b (1 - f)) for an end resting 2 h above the
    lower layer's centreline at the end of a free loop b long (foldvision.band_prior says
    why); the height's part is 0 where h or b is not a positive finite number."""
    h, b = float(half_thickness), float(free_length)
    height = -h / (b * (1.0 - end_reaction_fraction)) if (0 < h < np.inf and 0 < b < np.inf) else 0.0
    return NU_FRICTION_MEAN + height


def kappa_from_statics(lam: float, free_length: float,
                       end_reaction_fraction: tuple[float, float] = END_REACTION_FRACTION):
    """A prior (mean, sigma) on kappa from the free loop's vertical force balance.

    N_y grows by the weight along the sheet, so at the far end N_y(b) = N_0 + w g b = R, the
    layer's push on the end (>= 0). With p = -N_0 / B = 1 / lambda^2 and 1 / l_eg^3 = w g / B
    this gives kappa = lambda^3 / l_eg^3 = lambda / (b (1 - f)), f = R / (w g b): gravity's
    term is fixed by the loop's length and the end's share of its weight, not by l_eg. Only
    statics of the free part enter (no boundary condition at the far contact).
    """
    f, sf = end_reaction_fraction
    mean = lam / (free_length * (1.0 - f))
    return mean, mean * sf / (1.0 - f)


#: status of a fit stopped by its caller's ``abandon`` test (fit_elastica_touchdown)
ABANDONED = 4


class _Abandoned(Exception):
    """Raised from the Jacobian when the caller's ``abandon`` test holds at an iterate."""

    def __init__(self, u0, u0_err):
        super().__init__()
        self.u0, self.u0_err = u0, u0_err


def _u0_sigma(J, s2):
    """The contact's one sigma, sqrt(s^2 (J^T J)^-1 [0, 0]) (inf where J^T J is singular)."""
    try:
        return float(np.sqrt(np.linalg.inv(J.T @ J)[0, 0] * s2))
    except np.linalg.LinAlgError:
        return float("inf")


def _failed(status, message, direction, kind="liftoff") -> ElasticaOnset:
    nan = float("nan")
    return ElasticaOnset(False, status, message, nan, nan, direction, nan, nan, nan, nan, nan, 0,
                         kind=kind)
