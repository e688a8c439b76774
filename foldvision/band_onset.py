"""Lift-off of a thick band, from its upper edge.

A band tens of pixels thick hides its own onset: below a height of about its thickness the
rising sheet's centreline merges with the lower layer's band, so the refined trace starts a
third of H up and the centreline onset fit of :mod:`foldvision.onset` has nothing to hold
the contact (the 40 px range frame of ``foldvision bench vision`` ended ``no_liftoff``).

The band's upper edge, though, is visible all the way down: left of the contact it is the
flat layer's top, past it the inner edge of the rising sheet, one continuous curve. Where the
sheet is an elastic band of half-thickness h, that edge is the centreline offset by h along
its normal, and the centreline near the contact follows the local heavy elastica
(:func:`foldvision.onset.local_shape`, theta'' = (1 - kappa s) cos theta + nu sin theta from
a free contact). So the edge is read column by column (:mod:`foldvision.band_edge`: sub-pixel
half-level crossings in the frame, tracked from the trace's first point down onto the flat
layer, or up from the layer when the trace starts past 90 deg), and the offset curve of the
local elastica is fitted to it: contact u0, scale lambda, nu (and kappa when l_eg is not
given), the flat layer's edge level c and its tilt. h is half the band's width read across
the free loop. The layer's centreline is then c - h, which moves the table line onto it for
the rest of the fold measurement (:func:`band_liftoff` returns both, like the centreline
onset does). Where the trace starts beyond the model's window (theta > 1.15), the centreline
in between is the upper edge followed across the bulge, moved h into the band.

Measured with ``python -m foldvision.bench.bands`` (46 rendered frames, 9-40 px, both
polarities, tilt, gaps 1.5, 2.0 and resting ends at 2.6 l_eg): its figures are in the
README's band paragraph, rerun with the code.

Only the mechanics near the contact enters (no global fold solution: ``DESIGN.md``,
"Beware circularity").
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import least_squares

from .band_edge import (BAND_THETA, LOCAL_LEVEL_COLUMNS, _finite_median, _image_points, band_level, band_width,
                        column_levels, follow_edge, grid_crossings, median, sample, smoothed_levels,
                        signed_image, track_upper_edge, upper_normals)
from .band_edge import gradient_1d as _gradient        # (defined here before: its callers' name)
from .band_model import _edge_curve, _edge_partials
from .band_phase import phase_corrected
from .band_prior import nu_end_height
from .fit.small_lm import small_lm
from .kernels import Table
from .onset import _GRIDS, NU_SIGMA, _NU, ONSET_SOLVERS, kappa_from_statics, local_shape, onset_height

#: (the fit uses the edge up to band_edge.BAND_THETA = 1.15 rad, below onset.THETA_MAX = 1.3)
#: the half-level crossing needs the band's plateau resolved: thickness above this many blur
#: sigmas plus a few pixels (thinner sheets are the centreline onset's, which sees them whole)
MIN_THICKNESS_BLURS = 4.0
#: one-sigma error of the half-thickness h used for the normal offset (px): h from the free
#: band's width reads 20.02-20.03 px for a 40 px band on the renders, 0.25 px is a loose
#: bound; its effect on u0 goes into the contact's uncertainty through the gain d u0 / d h
HALF_THICKNESS_SIGMA_PX = 0.25
#: columns of flat layer the lift-off fit takes past the contact, in units of H and of t
FLAT_H, FLAT_T = 0.3, 3.0
#: ... of which the tracker reads this many times as long a flat run (see band_liftoff)
FLAT_READ = 2
#: columns sampled at once by the walk up from the trace's start to BAND_THETA (a few to a
#: few tens of columns on a steep edge: band_edge.track_upper_edge's chunk_columns)
UP_CHUNK_COLUMNS = 8
#: the fold measurement's band fits (band_liftoff, band_tip's touch-down tie) stop once an
#: undamped step would move their parameters by less than this many of their standard
#: errors (small_lm's sigma_tol; fit_band_onset's default stops at ftol): 0.1 sigma adds
#: 0.5% to an error in quadrature, where ftol alone ran on for 3-10 more evaluations of
#: relative cost changes of 1e-6-1e-4 (the edge model's piecewise-linear nodes make the
#: last steps fail and shrink instead of converging). On the study's band frames: 1008 ->
#: 656 evaluations, the contacts within 0.13 of their sigma of the ftol fits
SIGMA_TOL = 0.1


@dataclass(frozen=True)
class BandOnset:
    """A contact located from the band's upper edge (see the module docstring).

    Carries the same fields as :class:`foldvision.onset.ElasticaOnset` (u0 along the
    returned table, the centreline's local elastica lambda, kappa, nu, ``height``), so the
    fold measurement uses either alike; plus the edge it was fitted to."""

    success: bool
    status: int          # 0 ok; 1 not converged; 2 too few edge points; 3 at a bound; 4 no flat layer
    message: str
    u0: float            # contact along the (shifted) table, px
    u0_err: float        # one sigma: the fit's covariance and the half-thickness's share
    direction: int
    lam: float
    kappa: float
    nu: float
    offset: float        # always 0: the returned table sits on the layer's centreline
    rms: float           # normal rms of the edge about the fitted offset curve, px
    n: int
    edge_level: float = float("nan")      # c, the flat layer's top above the input table line
    tilt: float = 0.0                     # the layer's slope against that line, d v / d (direction u)
    half_thickness: float = float("nan")  # h used for the offset
    edge_u: np.ndarray | None = None      # the edge points fitted (input table's coordinates)
    edge_v: np.ndarray | None = None
    model_end_u: float = float("nan")     # the model is drawn from u0 to here (returned table) ...
    bridge_xy: np.ndarray | None = None   # ... then these centreline points (image x, y), read
                                          # off the edge, up to the trace's first point
    offset_gain: float = float("nan")     # the level is fitted: no separate level systematic
    pinned: tuple = ()                    # the shape parameters the fit left at a bound
    kind: str = "liftoff"                 # which contact's table (onset._GRIDS): a resting
                                          # end's touch-down is fitted on "touchdown"
    u0_gain_v: np.ndarray | None = None   # d u0 / d edge_v: the fit's linear response to the
                                          # edge's heights (a refit's shift, to first order)
    u0_gain_l_eg: float = float("nan")    # d u0 / d l_eg of a tied fit (kappa = (lambda / l_eg)^3),
                                          # the same linear response to the tie's l_eg

    @property
    def l_eg_px(self) -> float:
        return self.lam / np.cbrt(self.kappa) if self.kappa > 0 else float("inf")

    def height(self, u: np.ndarray) -> np.ndarray:
        """The centreline's height above the layer's centreline at ``u`` (returned table)."""
        return onset_height(self.direction * (np.asarray(u, float) - self.u0), self.lam, self.kappa, self.nu,
                            self.kind)


def statics_kappa(lam: float, lam_liftoff: float, free_length: float) -> float:
    """Gravity's share kappa = (lambda / l_eg)^3 at a touch-down of scale ``lam`` where l_eg
    is the free part's vertical balance's (:func:`foldvision.resting_end.l_eg_from_statics`:
    l_eg^3 = b / (lambda_L^-2 + lambda^-2)): kappa = (lambda^3 / lambda_L^2 + lambda) / b.
    The touch-down fits at l_eg re-derived from the last fit's lambda converge to the fit
    with this tie (their fixed point)."""
    return (lam**3 / lam_liftoff**2 + lam) / free_length


def statics_scale(kappa: float, lam_liftoff: float, free_length: float) -> float:
    """The lambda where :func:`statics_kappa` is ``kappa``: lambda^3 / lambda_L^2 + lambda =
    kappa b rises monotonically from 0, one real root (Cardano's)."""
    p, q = lam_liftoff**2, -kappa * free_length * lam_liftoff**2
    root = np.sqrt(0.25 * q * q + p**3 / 27.0)
    return float(np.cbrt(-0.5 * q + root) + np.cbrt(-0.5 * q - root))


def _failed(status: int, message: str, direction: int, u=None, v=None) -> BandOnset:
    nan = float("nan")
    return BandOnset(False, status, message, nan, nan, direction, nan, nan, nan, 0.0, nan, 0,
                     edge_u=u, edge_v=v)


def fit_band_onset(u: np.ndarray, v: np.ndarray, direction: int, *, half_thickness: float,
                   u0_guess: float, lam_guess: float, l_eg_px: float | None = None,
                   edge_sigma: float = 0.1, free_length: float | None = None,
                   nu_sigma: float | None = NU_SIGMA, nu_mean: float = 0.0, fit_tilt: bool = True,
                   kind: str = "liftoff", solver: str = "lm", sigma_tol: float | None = None,
                   statics_tie: tuple[float, float] | None = None) -> BandOnset:
    """Fit the local heavy elastica's upper edge (its centreline offset by ``half_thickness``
    along the normal) to edge heights ``v`` above the table line at ``u``.

    Fitted: the contact u0, lambda, nu (with the prior of :mod:`foldvision.onset`, of width
    ``nu_sigma``, centred on ``nu_mean``: :func:`foldvision.band_prior.nu_end_height`), the flat
    edge level c, its tilt against the table line (``fit_tilt``: the line can be a few
    hundredths of a degree off next to the contact, and the cubic onset turns 0.1 px of
    level into ~1 px of contact; the flat run pins the tilt), and kappa when ``l_eg_px`` is None (with the loop's statics prior when
    ``free_length`` is given). Each column's height is weighted by cos(theta) / edge_sigma:
    a column crosses an edge at angle theta with its normal scatter stretched 1/cos(theta).
    Returned u0 is in the input table's coordinates; :func:`band_liftoff` moves it onto the
    layer's line. ``kind="touchdown"``: a resting end's touch-down, on the touch-down's
    wider kappa table (:func:`foldvision.onset.fit_elastica_touchdown` says why).
    ``solver``: "lm", the small bounded Levenberg-Marquardt of :mod:`foldvision.fit.small_lm`
    (the default), or "trf", scipy's least_squares; both with the closed-form Jacobian.
    ``sigma_tol``: the LM also stops when its undamped step is below that share of the
    parameters' standard errors (None: at ftol, where it and "trf" agree to 0.01 sigma;
    the fold measurement's fits pass SIGMA_TOL). ``statics_tie`` (lambda_L, b), without
    ``l_eg_px``: kappa tied to lambda by the free part's vertical balance instead
    (:func:`statics_kappa`), where l_eg itself comes from that balance."""
    u, v = np.asarray(u, float), np.asarray(v, float)
    h = float(half_thickness)
    tie = statics_tie if l_eg_px is None else None
    free_kappa = l_eg_px is None and tie is None
    npar = 4 + free_kappa + fit_tilt
    if u.size < npar + 6:
        return _failed(2, f"too few upper-edge points for the band onset fit ({u.size})", direction, u, v)
    # the edge's own slope sets the weights (fixed during the fit, as a column's precision is)
    order = np.argsort(u)
    slope = _gradient(v[order], u[order])
    w = np.empty_like(v)
    w[order] = np.cos(np.arctan(np.abs(slope))) / edge_sigma
    minus_w = -w

    def unpack(p):
        u0, lam, nu, c = p[:4]
        if free_kappa:
            kappa = p[4]
        elif tie is not None:
            kappa = statics_kappa(lam, *tie)
        else:
            kappa = (lam / l_eg_px) ** 3
        return u0, lam, kappa, nu, c

    def model(p, hh=h):
        u0, lam, kappa, nu, c = unpack(p)
        ue, ve, _ = _edge_curve(lam, kappa, nu, hh, kind)
        x = direction * (u - u0)
        # the flat layer (x <= 0) is at 0: the edge's first node is the contact (0, 0), so
        # np.interp's left value is the model there
        edge = np.interp(x, ue, ve, left=0.0)
        if not fit_tilt:
            return np.add(edge, c, out=edge)
        # a small tilt g of the layer against the table line: the whole local picture
        # turned by g (heights gain g x; the along-table shift of g v is second order)
        m = p[-1] * x
        m += c
        m += edge
        return m

    n_prior = int(bool(nu_sigma)) + int(free_kappa and free_length is not None)

    def resid(p, hh=h):
        u0, lam, kappa, nu, c = unpack(p)
        out = np.empty(u.size + n_prior)
        np.multiply(w, v - model(p, hh), out=out[: u.size])
        if nu_sigma:
            out[u.size] = (nu - nu_mean) / nu_sigma
        if free_kappa and free_length is not None:
            mean, sd = kappa_from_statics(lam, free_length)
            out[-1] = (kappa - mean) / sd
        return out

    last_jac = []

    def jac(p):
        """The Jacobian in closed form: u0, c and the tilt as the model shifts along x or is
        linear in them; lambda, kappa, nu through the edge's nodes (:func:`_edge_partials`).
        (Forward differences of those three, under scipy's trust-region solver, took ~10 ms
        a fit on a 40 px band, most of the band lift-off's time.)"""
        u0, lam, kappa, nu, c = unpack(p)
        x = direction * (u - u0)
        past = x > 0                 # (the flat rows: zero but for the level and the tilt)
        J = np.zeros((u.size + n_prior, npar))
        slope, d_lam, d_kappa, d_nu = _edge_partials(x, lam, kappa, nu, h, kind) * (w * past)
        last_jac[:] = [np.array(p, float), d_kappa]     # (the tie's l_eg response reuses it)
        J[: u.size, 3] = minus_w
        if fit_tilt:
            J[: u.size, 0] = direction * (w * p[-1] + slope)
            J[: u.size, -1] = minus_w * x
        else:
            J[: u.size, 0] = direction * slope
        if free_kappa:
            J[: u.size, 4] = -d_kappa
        elif tie is not None:                   # kappa = (lambda^3 / lambda_L^2 + lambda) / b
            d_lam = d_lam + d_kappa * ((3.0 * lam**2 / tie[0] ** 2 + 1.0) / tie[1])
        else:                                   # kappa = (lambda / l_eg)^3 moves with lambda
            d_lam = d_lam + d_kappa * (3.0 * lam**2 / l_eg_px**3)
        J[: u.size, 1] = -d_lam
        J[: u.size, 2] = -d_nu
        row = u.size
        if nu_sigma:
            J[row, 2] = 1.0 / nu_sigma
            row += 1
        if free_kappa and free_length is not None:
            mean, sd = kappa_from_statics(lam, free_length)
            J[row, 1], J[row, 4] = -kappa / (lam * sd), 1.0 / sd
        return J

    kappas = _GRIDS[kind]
    flat = direction * (u - u0_guess) < 0
    c0 = float(median(v[flat])) if flat.sum() >= 3 else float(np.min(v))
    p0 = [u0_guess, lam_guess, 0.0, c0] + ([0.15 if kind == "liftoff" else 1.0] if free_kappa else []) + ([0.0] if fit_tilt else [])
    lam_lo, lam_hi = 0.05 * lam_guess, 20 * lam_guess
    if not free_kappa:
        # kappa = (lambda / l_eg)^3 must stay on the family's table: past its last row the
        # shape is held at that row's, flat in lambda's gravity share while the Jacobian
        # still carries it (a touch-down tie started at lambda 2.3 l_eg, kappa 12, crawled
        # 39 evaluations into a false minimum there)
        if tie is not None:
            lam_lo = max(lam_lo, statics_scale(kappas[0], *tie))
            lam_hi = min(lam_hi, statics_scale(kappas[-1], *tie))
        else:
            lam_lo = max(lam_lo, l_eg_px * float(np.cbrt(kappas[0])))
            lam_hi = min(lam_hi, l_eg_px * float(np.cbrt(kappas[-1])))
    lo = [-np.inf, lam_lo, _NU[0], -np.inf] + ([kappas[0]] if free_kappa else []) + ([-0.05] if fit_tilt else [])
    hi = [np.inf, lam_hi, _NU[-1], np.inf] + ([kappas[-1]] if free_kappa else []) + ([0.05] if fit_tilt else [])
    p0 = np.clip(p0, np.array(lo) + 1e-9, np.array(hi) - 1e-9)
    x_scale = [1.0, lam_guess, 0.1, 0.1] + ([0.1] if free_kappa else []) + ([0.001] if fit_tilt else [])
    if solver not in ONSET_SOLVERS:
        raise ValueError(f"solver must be one of {ONSET_SOLVERS}, got {solver!r}")
    try:
        if solver == "lm":
            res = small_lm(resid, jac, p0, bounds=(lo, hi), x_scale=x_scale, max_nfev=400,
                           xtol=1e-6, ftol=1e-6, sigma_tol=sigma_tol)
        else:
            # tolerances 1e-6, not 1e-8: the contact moves by under 0.002 px (its sigma is
            # 0.2-0.65 px) and the fit takes a fifth fewer evaluations (one of 5-7 for the LM)
            res = least_squares(resid, p0, jac=jac, bounds=(lo, hi), x_scale=x_scale, max_nfev=400,
                                xtol=1e-6, ftol=1e-6)
    except ValueError as exc:          # residuals not finite at the start (NaN edge heights)
        return _failed(1, f"band onset fit failed: {exc}", direction, u, v)
    u0, lam, kappa, nu, c = unpack(res.x)
    u0_gain_l_eg = float("nan")
    r = res.fun[: u.size]
    s2 = float(r @ r) / max(u.size - npar, 1)
    J = res.jac
    try:
        JtJ_inv = np.linalg.inv(J.T @ J)
        err = float(np.sqrt(JtJ_inv[0, 0] * s2))
        # how far u0 moves per unit change of each edge height (the residuals move by w dv;
        # the linearised refit's step is -(J^T J)^-1 J^T of that)
        u0_gain_v = -(JtJ_inv[0] @ J[: u.size].T) * w
        # the covariance spreads one residual scale over every column, set by the rise's
        # hundred-odd; a flat run of a few columns carries the level c and the tilt at
        # gains of a few px of contact per px of height, with a scatter of its own (a
        # column a few tenths off, where the layer's light or the pixel phase differs).
        # The sandwich estimate, each column's own residual through its own gain (and
        # its leverage undone: a short flat run's residuals shrink onto the fitted c and
        # tilt), carries that; the stated sigma is the larger of the two
        Ju = J[: u.size]
        lev = np.clip(np.einsum("ij,jk,ik->i", Ju, JtJ_inv, Ju), 0.0, 0.9)
        err_sandwich = float(np.sqrt(np.sum((u0_gain_v * r / w / (1.0 - lev)) ** 2)))
        err = max(err, err_sandwich)
        # how far u0 moves per px of error in h: the linearised response to the residuals'
        # change with h
        dr = resid(res.x, h + 0.5) - resid(res.x, h - 0.5)
        gain_h = float(abs((JtJ_inv @ (J.T @ dr))[0]))
        if not free_kappa:
            # a tied fit's kappa = (lambda / l_eg)^3 moves with l_eg at fixed lambda by
            # -3 kappa / l_eg: the residuals w (v - model) by +3 kappa / l_eg w d model / d kappa
            # (the statics' tie: the same, l_eg scaled at fixed lambda, kappa's balance with it)
            l_eg = l_eg_px if tie is None else lam / float(np.cbrt(kappa))
            if last_jac and np.array_equal(last_jac[0], res.x):
                d_kappa = last_jac[1]            # the solver's last Jacobian was at res.x
            else:
                x = direction * (u - u0)
                d_kappa = _edge_partials(x, lam, kappa, nu, h, kind)[2] * (w * (x > 0))
            dr_l = np.zeros(J.shape[0])
            dr_l[: u.size] = d_kappa * (3.0 * kappa / l_eg)
            u0_gain_l_eg = float(-(JtJ_inv[0] @ (J.T @ dr_l)))
    except np.linalg.LinAlgError:
        err, gain_h, u0_gain_v = float("inf"), float("inf"), None
    err = float(np.hypot(err, gain_h * HALF_THICKNESS_SIGMA_PX))
    names = ["u0", "lambda", "nu", "c"] + (["kappa"] if free_kappa else []) + (["tilt"] if fit_tilt else [])
    pinned = tuple(n for n, x, a, b in zip(names, res.x, lo, hi) if n != "u0" and min(x - a, b - x) <= 1e-6)
    at_bound = bool(pinned)
    n_flat = int(np.sum(direction * (u - u0) < 0))
    n_rise = int(np.sum(direction * (u - u0) > 0))
    rms = float(np.sqrt(np.mean((r * edge_sigma) ** 2)))   # w (v - model) edge_sigma: normal distance
    if not res.success:
        status, msg = 1, f"band onset fit did not converge: {res.message}"
    elif at_bound:
        status, msg = 3, f"band onset fit: {', '.join(pinned)} ran to its bound"
    elif n_flat < 5 or n_rise < 10:
        status, msg = 4, (f"band onset fit: the contact is not between flat and rising edge points "
                          f"({n_flat} flat, {n_rise} rising)")
    else:
        status, msg = 0, "ok"
    return BandOnset(status == 0, status, msg, float(u0), err, direction, float(lam), float(kappa), float(nu),
                     0.0, rms, int(u.size), edge_level=float(c), tilt=float(res.x[-1]) if fit_tilt else 0.0,
                     half_thickness=h, edge_u=u, edge_v=v, pinned=pinned, kind=kind, u0_gain_v=u0_gain_v,
                     u0_gain_l_eg=u0_gain_l_eg)


def band_liftoff(gray: np.ndarray, table: Table, xy_path: np.ndarray, direction: int, H_trace: float, *,
                 l_eg_px: float | None = None) -> tuple[BandOnset, Table]:
    """Lift-off of a thick band from its upper edge; returns the contact and the table line
    moved onto the layer's centreline next to it (``u0`` is along that line).

    ``gray``: the frame; ``xy_path``: the refined trace, ordered from the lift-off foot;
    ``direction``: +1 when the sheet rises towards +u. The edge is read in the frame itself,
    not in a background-subtracted signal: there the flat layer vanishes wherever it lies on
    a table darker (or brighter) in the same sense as the sheet, and its top edge with it."""
    t, s = float(table.thickness_px), max(float(table.blur_px), 0.3)
    if not t >= MIN_THICKNESS_BLURS * s + 4.0:
        return _failed(2, f"band onset: a {t:.1f} px sheet is too thin for its edges to be read apart "
                          f"(needs {MIN_THICKNESS_BLURS * s + 4.0:.1f} px at blur {s:.2f} px)", direction), table
    img = signed_image(gray, table)
    xy = np.asarray(xy_path, float)
    near = slice(0, max(10, len(xy) // 3))
    nrm = upper_normals(xy, table, 0, near.stop)            # (the trace's first third only)
    # read where the trace crosses the pixel grid, not at its points (see grid_crossings)
    gxy, gn, third = grid_crossings(xy[near], nrm[near], also_every=3)
    level = band_level(img, gxy, gn, 0.5 * t + 3.0 * s + 3.0)
    if not np.isfinite(level):
        return _failed(2, "band onset: the band does not stand out of its background", direction), table
    # the half-thickness from the free band itself (see band_width)
    # (every 3rd row and column: a median)
    width = band_width(img, gxy[third], gn[third], level, t + 6.0 * s + 6.0, inner_reach=0.5 * t + 3.0 * s + 4.0)
    h = 0.5 * (width if np.isfinite(width) else t)
    # the tracker starts on the upper edge next to the trace's first point, on the table's
    # integer columns: it reads columns u_start + k, and a start off that grid would move
    # every one of them with any sub-pixel change of the trace's first point (each column
    # then reads other pixel noise: the contact moved by up to its sigma)
    edge0 = xy[0] + h * nrm[0]
    u_start, v_start = float(np.round(table.along(edge0))), float(table.height(edge0))
    flat_cols = int(max(FLAT_H * H_trace, FLAT_T * t))
    # the tracker counts a flat run from where the edge first comes within a pixel of its
    # level, up the rise's cubic foot ((6 lambda^2 px)^(1/3), ~40 px at lambda = 100 px)
    # short of the contact and wherever noise first lets it: it reads twice flat_cols, and
    # the fit's window is cut at flat_cols past the contact's first guess below, so that
    # the window's flat end is the image's, not where that run happened to start (one
    # column of level more or less at a time moved the contact by a tenth of its sigma)
    ue, ve = track_upper_edge(img, table, u_start, v_start, direction, level=level,
                              flat_columns=FLAT_READ * flat_cols)
    if ue.size >= 3:
        # and up from there until the edge is steeper than BAND_THETA, where the fit's window
        # ends: the window's top is then the edge's own, not the trace's first point (a
        # start one column up or down, a sub-pixel change of that point, added or dropped
        # the rise's highest column, the most telling of lambda: 0.1-0.15 sigma of contact)
        up_u, up_v = track_upper_edge(img, table, float(ue[0]) + direction, float(2.0 * ve[0] - ve[1]), direction,
                                      level=level, flat_columns=10**6, max_columns=max(int(H_trace), 20),
                                      towards_rise=True, chunk_columns=UP_CHUNK_COLUMNS)
        if up_u.size and abs(float(up_v[0]) - float(ve[0])) < 4.0 + 3.0 * abs(float(ve[0] - ve[1])):
            ue, ve = np.concatenate([up_u[::-1], ue]), np.concatenate([up_v[::-1], ve])
    if ue.size < 20 or np.sum(ve < np.min(ve, initial=np.inf) + 1.0) < 10:
        # no rising upper edge next to the trace's start (it starts past 90 deg) or the
        # walk down never reached the flat layer: walk up from the layer instead, from
        # half-way between the trace's feet (under the loop, between the end and the rise;
        # on the integer columns, as above)
        u_mid = float(np.round(0.5 * (float(table.along(xy[0])) + float(table.along(xy[-1])))))
        ue, ve = track_upper_edge(img, table, u_mid, h, direction, level=level, flat_columns=flat_cols,
                                  towards_rise=True)
    if ue.size < 20:
        return _failed(2, f"band onset: only {ue.size} columns of upper edge were read", direction, ue, ve), table
    # the edge's angle over chords of a few columns; the fit window stops at BAND_THETA
    k = 3
    order = np.argsort(direction * ue)
    uo, vo = ue[order], ve[order]
    ang = np.arctan2(np.pad(vo, k, mode="edge")[2 * k:] - np.pad(vo, k, mode="edge")[:-2 * k],
                     np.abs(np.pad(uo, k, mode="edge")[2 * k:] - np.pad(uo, k, mode="edge")[:-2 * k]))
    steep = np.flatnonzero(ang > BAND_THETA)
    stop = int(steep[0]) if steep.size else len(uo)
    uo, vo = uo[:stop], vo[:stop]
    # each crossing's error from where the edge falls between pixel centres taken out: it
    # averages away up the rise but not along a flat layer lying within a degree of the
    # pixel rows, and the cubic rise turns such a level error into several times that much
    # contact (band_phase)
    vo = phase_corrected(table, uo, vo, float(table.blur_px))
    # the flat layer's edge: its level and scatter, and the first guess of the contact from
    # the cubic start of the rise above it, x^3 = 6 lambda^2 dv
    n_flat = max(5, min(flat_cols, len(vo) // 3))
    c0 = float(median(vo[:n_flat]))
    edge_sigma = max(1.4826 * float(median(np.abs(vo[:n_flat] - c0))), 0.02)
    lam0 = 0.56 * H_trace if l_eg_px is None else l_eg_px / 1.9
    rise = (vo - c0 > 2.0) & (vo - c0 < 0.15 * H_trace)
    if rise.sum() < 3:
        return _failed(2, "band onset: the upper edge never rises off the flat layer", direction, uo, vo), table
    u0_guess = float(median(uo[rise] - direction * np.cbrt(6 * lam0**2 * (vo[rise] - c0))))
    near_contact = direction * (uo - u0_guess) > -flat_cols
    uo, vo = uo[near_contact], vo[near_contact]
    # the crossings' scatter from the window's own flat columns (the same columns whatever
    # the tracker's run read beyond them)
    flat_win = direction * (uo - u0_guess) < 0
    if flat_win.sum() >= 5:
        c_win = float(median(vo[flat_win]))
        edge_sigma = max(1.4826 * float(median(np.abs(vo[flat_win] - c_win))), 0.02)
    arc = float(np.sum(np.hypot(*np.diff(xy, axis=0).T)))
    # the free loop's length for the statics prior on kappa: the trace, plus the stretch
    # from the contact to its first point, plus the last point's drop to the end; the end
    # rests on the lower layer, its centreline one thickness (2 h) above the layer's, so
    # only the height beyond that is free sheet (counted whole, the prior read the loop
    # 1.5 t long on the renders: kappa ~5% low at t = 0.3 l_eg, the contact early)
    end_drop = max(float(table.height(xy[-1])) - 2.0 * h, 0.0)
    free_length = arc + abs(float(table.along(xy[0])) - u0_guess) + float(table.height(xy[0])) + end_drop
    on = fit_band_onset(uo, vo, direction, half_thickness=h, u0_guess=u0_guess, lam_guess=lam0,
                        l_eg_px=l_eg_px, edge_sigma=edge_sigma, free_length=free_length,
                        nu_mean=nu_end_height(h, free_length), sigma_tol=SIGMA_TOL)
    if not on.success:
        return on, table
    on = _with_level_systematic(on, img, table, gxy, level, s)
    # the layer's centreline lies h below its top edge: the table line moved onto it (its
    # level and tilt at the contact); u0 is then re-read along the moved line
    e0 = on.edge_level - h
    x1, y1 = _image_points(table, np.array([on.u0, on.u0 + 100.0 * direction]),
                           np.array([e0, e0 + 100.0 * on.tilt]))
    slope = float((y1[1] - y1[0]) / (x1[1] - x1[0]))
    lift_table = replace(table, slope=slope, row0=float(y1[0] - slope * x1[0]), thickness_px=2.0 * h)
    on = replace(on, u0=float(lift_table.along(np.array([x1[0], y1[0]]))))
    return _with_bridge(on, img, lift_table, xy, level), lift_table


#: an erf edge of blur sigma s read at a level off its half-way by a fraction f of the
#: contrast crosses sqrt(2 pi) f s away (Phi'(0) = 1 / sqrt(2 pi))
LEVEL_SHIFT_BLURS = float(np.sqrt(2.0 * np.pi))


def _with_level_systematic(on: BandOnset, img, table: Table, gxy: np.ndarray, level: float, blur: float) -> BandOnset:
    """The contact's error from reading the whole edge at one level, added to its sigma.

    Under a shadow or a light gradient the half level next to the edge changes along it,
    and each crossing moves by LEVEL_SHIFT_BLURS blur sigmas per contrast fraction of the
    level's error there. Re-reading the crossings at a level per column added noise of its
    own (0.5-1 sigma of contact); here the local half levels (band_edge.local_levels, a
    running median) only estimate that shift, pushed through the fit's linear response
    d u0 / d v (a constant or a ramp along u the fit's level c and tilt take up: the
    response sums to nil against both). Columns within a blur reach of the contact are
    bridged over: there the background sample next to the layer sees the rising sheet's
    blurred side, whatever the light. The estimate carries the levels' own noise, which is
    no error of the contact (its crossings do not use them): its variance, from the
    per-column levels' scatter through the running mean of the response (a median's
    pi / 2 in variance), is taken out of the estimate's square."""
    if on.u0_gain_v is None or on.edge_u is None:
        return on
    u, v, g = on.edge_u, on.edge_v, on.u0_gain_v
    x = on.direction * (u - on.u0)
    plateau = float(_finite_median(sample(img, gxy)))
    contrast = 2.0 * (plateau - level)
    if not contrast > 0:
        return on
    raw = column_levels(img, table, u, v, on.half_thickness, blur)
    lv = smoothed_levels(raw)
    use = np.isfinite(lv) & (np.abs(x) > 3.0 * blur + 4.0)
    if use.sum() < 10:
        return on
    k = LEVEL_SHIFT_BLURS * blur / contrast
    shift = float(g @ (k * (np.interp(x, x[use], lv[use]) - level)))
    # (differences a few blur sigmas apart: the pixel noise the PSF blurred is shared by
    # neighbouring columns, and their first differences would cancel part of it)
    lag = int(np.ceil(3.0 * blur)) + 1
    fin = raw[np.isfinite(raw)]
    d = fin[lag:] - fin[:-lag]
    noise = 1.4826 * float(median(np.abs(d - median(d)))) / np.sqrt(2.0) if d.size >= 5 else 0.0
    w = min(LOCAL_LEVEL_COLUMNS, g.size)
    g_run = np.convolve(g, np.ones(w) / w, mode="same")
    var_noise = 0.5 * np.pi * (k * noise) ** 2 * float(g_run @ g_run)
    sys2 = max(shift * shift - var_noise, 0.0)
    return replace(on, u0_err=float(np.sqrt(on.u0_err**2 + sys2)))


def _with_bridge(on: BandOnset, img, lift_table: Table, xy: np.ndarray, level: float) -> BandOnset:
    """The centreline from where the fitted model stops being used (BAND_THETA) to the
    trace's first point, when the trace starts beyond it: the upper edge followed up from
    there (past 90 deg if need be) and moved h along its normal, into the band. A trace
    starting within the model's window needs none."""
    d, h = on.direction, on.half_thickness
    X, Y, S = local_shape(on.kappa, on.nu, on.kind)
    k = int(np.searchsorted(np.arctan(S), BAND_THETA))
    if k >= len(X) or k < 2:
        return on
    end_u = on.u0 + d * on.lam * X[k]
    u_first = float(lift_table.along(xy[0]))
    if float(lift_table.height(xy[0])) <= on.lam * Y[k]:
        return replace(on, model_end_u=u_first)
    # the model's centreline point and tangent at BAND_THETA, the edge h along its normal
    th = float(np.arctan(S[k]))
    cx, cy = _image_points(lift_table, np.array([end_u]), np.array([on.lam * Y[k]]))
    c0 = np.array([cx[0], cy[0]])
    ax, ay = _image_points(lift_table, np.array([end_u, end_u + d * np.cos(th)]),
                           np.array([on.lam * Y[k], on.lam * Y[k] + np.sin(th)]))
    tvec = np.array([ax[1] - ax[0], ay[1] - ay[0]])
    nrm_up = upper_normals(np.stack([c0, c0 + tvec]), lift_table)[0]
    arc = np.hypot(*(xy[0] - c0)) * 2.0 + 20.0
    edge, n_bg = follow_edge(img, c0 + h * nrm_up, tvec, level, stop=xy[0], stop_offset=h, max_steps=int(arc))
    centre = edge - h * n_bg
    if len(edge) < 3 or np.hypot(*(centre[-1] - xy[0])) > 2.0:
        return on          # the edge was lost: the model is drawn up to the trace, as before
    return replace(on, model_end_u=float(end_u), bridge_xy=centre[1:])
