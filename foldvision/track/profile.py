"""The sheet's free end, to sub-pixel precision, from the intensity profile around it.

Pixels in, pixels out (x = column, y = row, origin at the centre of pixel (0, 0)). Used by
:mod:`foldvision.track`; nothing here opens a file or keeps state between frames.

The model. Near its free end a sheet is straight (the free end carries no moment, so its
curvature vanishes there), and the renderer's square end, blurred by the optics, gives an
*along-tangent* profile of the signal integrated across the sheet that is an error-function
step: ``P(u) = c + A Phi((u0 - u) / s)``. Its half-level point ``u0`` is the end. Motion blur
during the exposure averages such steps over the end's positions; for a uniform motion the
average of symmetric steps is symmetric about the mid-exposure position, so ``u0`` is the
tip at mid-exposure, whatever the blur length (the fitted ``s`` grows with it). The signal
is summed across with the band's expected profile as weights (a matched filter; the blurred
square end is separable, so weights across do not move the step). The *lateral* position is
the centroid of the signal across the sheet, fitted along the last stretch of the sheet by
the free end's a + b x + c x^4 (no moment nor shear at the end: the curvature grows as x^2),
or a quadratic if the end is curved after all, and read off at ``u0`` (the centroid of a
motion-blurred band is its mean position over the exposure, again mid-exposure). Rows that
hold more signal than the sheet (a fibre, a speck) are left out, the fit is started from a
trimmed one, and a foreign object at the end itself grows the stated errors.

Why a fit and not a threshold crossing: the fit uses the whole step (tens of samples), so
its noise is several times lower than that of the two samples bracketing a crossing, and
its covariance gives the uncertainty.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.special import ndtr

_SQRT_2PI = np.sqrt(2.0 * np.pi)
#: profiles are sampled every STEP px along and across; neighbouring samples of a bilinear
#: interpolation share pixels, so a fit's formal variance is scaled by 1 / STEP per axis
STEP = 0.5
#: the end's own rows may lie this far off the band's line behind them before the end is
#: taken to hold something else (a fibre, a speck) and its errors grow by the offset:
#: twice the largest offset of a clean end in flight on the bench's prescribed clips
#: (0.13 px; 2.5 px with a fibre at the end). Frames of the simulated and the blurred
#: clips just before the landing reach 0.5-0.8 px: their errors grow too
END_OFFSET_PX = 0.25


def core_half(thickness: float, blur: float, spread: float) -> float:
    """Half-width of the band across the sheet whose signal the along profile sums (px):
    the sheet, its blur and its smear. The strip around it (the lateral fit's, and the
    background beyond) is wider; a loose fibre or a speck there would add to the profile
    near the end and pull the step (tip error on a clip with fibres: 0.68 -> 0.51 px)."""
    return 0.5 * thickness + 1.5 * blur + 0.5 * spread + 0.5


@dataclass(frozen=True)
class EndFit:
    """One refinement of the end: position, direction and how well each is known (px)."""

    xy: np.ndarray            # (2,) the end, x, y
    direction: np.ndarray     # (2,) unit tangent, pointing out of the sheet
    along_err: float          # one sigma along the tangent
    lateral_err: float        # one sigma across it
    level: float              # plateau A of the along profile: signal x px across the sheet
    edge_px: float            # fitted width s of the step (blur along the tangent)
    offset: float             # fitted c (residual background beyond the end)
    ok: bool
    reason: str = ""
    end_offset: float = 0.0   # the end's own rows off the band's line behind them (px)


def sample_strip(sig: np.ndarray, origin, d, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``sig`` at ``origin + u d + v n`` (n = d turned +90 deg), shape (len(u), len(v)).

    Samples outside ``sig`` are NaN (bilinear interpolation, pixel centres at integers).
    """
    n = np.array([-d[1], d[0]])
    X = origin[0] + u[:, None] * d[0] + v[None, :] * n[0]
    Y = origin[1] + u[:, None] * d[1] + v[None, :] * n[1]
    out = cv2.remap(sig, X.astype(np.float32), Y.astype(np.float32), cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_CONSTANT, borderValue=np.nan)
    h, w = sig.shape
    outside = (X < 0) | (Y < 0) | (X > w - 1) | (Y > h - 1)
    out[outside] = np.nan
    return out


def fit_step(u: np.ndarray, P: np.ndarray, u0: float, s0: float, iters: int = 30,
             w: np.ndarray | None = None, p0=None):
    """Least squares of ``c + A Phi((u0 - u) / s)`` (Levenberg-Marquardt, 4 parameters),
    weighted by ``w`` if given, from ``p0`` = [c, A, u0, s] if given.

    Returns ``(params [c, A, u0, s], covariance (4, 4), residual rms)``; the covariance is
    ``rms^2 (J^T W J)^-1`` at the solution, not yet corrected for correlated samples.
    """
    w = np.ones_like(u) if w is None else w
    if p0 is None:
        inside = P[u < u0 - 2 * s0 - 1]
        beyond = P[u > u0 + 2 * s0 + 1]
        c = float(np.mean(beyond)) if beyond.size else 0.0
        A = float(np.mean(inside)) - c if inside.size else float(P.max() - c)
        p = np.array([c, A, u0, max(s0, 0.3)])
    else:
        p = np.array(p0, float)

    def model(q):
        z = (q[2] - u) / q[3]
        Phi = ndtr(z)
        phi = np.exp(-0.5 * z * z) / _SQRT_2PI
        J = np.stack([np.ones_like(u), Phi, q[1] * phi / q[3], -q[1] * phi * z / q[3]], 1)
        return q[0] + q[1] * Phi, J

    M, J = model(p)
    cost = float(np.sum(w * (P - M) ** 2))
    lam = 1e-3
    for _ in range(iters):
        Jw = J * w[:, None]
        A_ = Jw.T @ J
        g = Jw.T @ (P - M)
        try:
            step = np.linalg.solve(A_ + lam * np.diag(np.diag(A_) + 1e-12), g)
        except np.linalg.LinAlgError:
            break
        trial = p + step
        trial[3] = np.clip(trial[3], 0.2, 50.0)
        Mt, Jt = model(trial)
        ct = float(np.sum(w * (P - Mt) ** 2))
        if ct < cost:
            converged = abs(step[2]) < 2e-4 and abs(step[3]) < 2e-3
            p, M, J, cost = trial, Mt, Jt, ct
            lam *= 0.3
            if converged:
                break
        else:
            lam *= 10.0
            if lam > 1e8:
                break
    dof = max(1.0, float(np.sum(w)) - 4)
    rms = np.sqrt(cost / dof)
    try:
        cov = rms ** 2 * np.linalg.inv((J * w[:, None]).T @ J)
    except np.linalg.LinAlgError:
        cov = np.full((4, 4), np.inf)
    return p, cov, rms


def _tukey(r: np.ndarray, scale: float) -> np.ndarray:
    z = r / (4.685 * scale)
    return np.where(np.abs(z) < 1.0, (1.0 - z * z) ** 2, 0.0)


def robust_step(u: np.ndarray, P: np.ndarray, u0: float, s0: float, *, rounds: int = 3):
    """:func:`fit_step`, then reweighted (Tukey biweight) while the residuals hold outliers:
    a loose fibre, a speck of dust or a neighbouring object crossing the strip adds a bump to
    the profile that least squares would bend the step towards."""
    p, cov, rms = fit_step(u, P, u0, s0)
    for _ in range(rounds):
        c, A, m0, sw = p
        r = P - (c + A * ndtr((m0 - u) / sw))
        scale = 1.4826 * float(np.median(np.abs(r - np.median(r))))
        if not scale > 0 or np.max(np.abs(r)) < 4.0 * scale:
            break
        w = _tukey(r, scale)
        if w.sum() < 0.5 * u.size:
            break
        p, cov, rms = fit_step(u, P, m0, sw, w=w, p0=p)
    return p, cov, rms


def _trimmed_start(V: np.ndarray, y: np.ndarray, w: np.ndarray, coef: np.ndarray, *,
                   keep: float = 0.6, steps: int = 6) -> np.ndarray:
    """Least-trimmed-squares start (concentration steps): the weighted fit on the ``keep``
    fraction of points it fits best, repeated until that set stops changing. A fibre or a
    speck spoils a contiguous run of rows (seen: 9 of 35, the centroid 1.4 px off there);
    a plain least-squares start bends towards them, its residual scale grows with the bend
    and a reweighting started from it no longer tells them apart (the end's lateral
    position was 1.8 px off). ``coef``: the fit on all points, where it starts."""
    n, m = V.shape
    h = max(m + 3, int(np.ceil(keep * n)))
    sel = np.ones(n, bool)
    sw = np.sqrt(w)
    for _ in range(steps):
        r = np.abs(y - V @ coef)
        new = np.zeros(n, bool)
        new[np.argpartition(r, h - 1)[:h]] = True
        if np.array_equal(new, sel):
            break
        sel = new
        coef, *_ = np.linalg.lstsq(V[sel] * sw[sel, None], y[sel] * sw[sel], rcond=None)
    return coef


def _poly_at_zero(x: np.ndarray, y: np.ndarray, w: np.ndarray, powers=(0, 1), *,
                  rounds: int = 3):
    """Weighted fit of y(x) by the monomials x^k, k in ``powers`` (starting 0, 1),
    reweighted (Tukey) while it has outliers: value and slope at x = 0, the value's sigma
    (weights are relative; the scale comes from the weighted residuals) and the curved
    terms' coefficients {k: c_k, k >= 2}. With outliers, the reweighting starts from a
    trimmed fit (:func:`_trimmed_start`), not from the least-squares one they bent."""
    V = np.stack([x ** k for k in powers], 1)
    deg = len(powers) - 1
    w0 = w.copy()
    sw = np.sqrt(w)
    coef, *_ = np.linalg.lstsq(V * sw[:, None], y * sw, rcond=None)
    res = y - V @ coef
    for k in range(rounds):
        if k == 0 and x.size >= 2 * (deg + 4):
            # outliers are judged against the trimmed fit: the least-squares one can bend
            # so far towards a run of them that they no longer stand out from its residuals
            trial = y - V @ _trimmed_start(V, y, w0, coef)
            scale = 1.4826 * float(np.median(np.abs(trial - np.median(trial))))
            if not scale > 0 or np.max(np.abs(trial)) < 4.0 * scale:
                break
            res = trial
        else:
            scale = 1.4826 * float(np.median(np.abs(res - np.median(res))))
            if not scale > 0 or np.max(np.abs(res)) < 4.0 * scale:
                break
        wn = w0 * _tukey(res, scale)
        if (wn > 0).sum() < deg + 4:
            break
        w = wn
        sw = np.sqrt(w)
        coef, *_ = np.linalg.lstsq(V * sw[:, None], y * sw, rcond=None)
        res = y - V @ coef
    s2 = float(np.sum(w * res ** 2)) / max(1, int((w > 0).sum()) - deg - 1)
    try:
        cov = s2 * np.linalg.inv((V * w[:, None]).T @ V)
    except np.linalg.LinAlgError:
        cov = np.full((deg + 1, deg + 1), np.inf)
    slope = float(coef[1]) if deg >= 1 else 0.0
    return float(coef[0]), slope, float(np.sqrt(max(cov[0, 0], 0.0))), \
        {k: float(c) for k, c in zip(powers, coef) if k >= 2}


def _typical_rows(mass: np.ndarray, good: np.ndarray, *, floor: float = 0.05) -> np.ndarray:
    """Rows whose signal across the strip is the sheet's alone. Near its end the sheet is
    straight and uniform, so every row holds the same signal (thickness x contrast, whatever
    the blur); a row holding more has something else in it too: a fibre leaving the sheet
    or crossing the strip (seen: +10 to +35 % over a run of 9 rows), a speck. Kept: rows
    within 4 robust sigma of the median, or ``floor`` of it, above it; all rows if fewer
    than half would stay. Rows holding less are kept: near the layer the background filter
    lowers the sheet's signal unevenly (a test on both sides dropped good rows there)."""
    m = mass[good]
    if m.size < 8:
        return np.ones(mass.size, bool)
    med = float(np.median(m))
    tol = max(4.0 * 1.4826 * float(np.median(np.abs(m - med))), floor * med)
    keep = mass - med <= tol
    return keep if (keep & good).sum() >= max(8, 0.5 * m.size) else np.ones(mass.size, bool)


def _curved_end(x: np.ndarray, y: np.ndarray, w: np.ndarray, *, z: float = 3.0) -> bool:
    """Whether a + b x + c x^2 (an end with a curvature of its own) fits the centreline
    better than the free end's a + b x + c x^4 by more than ``z`` sigma of the noise
    (weighted residual sums; neighbouring samples share pixels, hence / STEP)."""
    sw = np.sqrt(w)

    def rss(V):
        coef, *_ = np.linalg.lstsq(V * sw[:, None], y * sw, rcond=None)
        return float(np.sum(w * (y - V @ coef) ** 2))
    one = np.ones_like(x)
    r2, r4 = rss(np.stack([one, x, x * x], 1)), rss(np.stack([one, x, x ** 4], 1))
    return r4 - r2 > z * z * r2 / max(1, x.size - 3) / STEP


def _end_rows_offset(S, u, v, rows, u0, off, slope, thr, mass_ref) -> float:
    """How far the centroid of the end's own rows (``rows``: the step, from which the along
    fit reads the end) lies from the band's line fitted behind them, px (mass-weighted
    rms). On a clean end they continue the band; a fibre or a speck at the end itself,
    where no row of the plateau shows it, pulls them off it."""
    W = np.clip(S[rows] - thr, 0.0, None)
    m = W.sum(axis=1)
    ok = m > 0.25 * mass_ref
    if ok.sum() < 2:
        return 0.0
    r = (W[ok] @ v) / m[ok] - (off + slope * (u[rows][ok] - u0))
    return float(np.sqrt(np.sum(m[ok] * r * r) / np.sum(m[ok])))


def band_template(v: np.ndarray, thickness: float, blur: float, spread: float) -> np.ndarray:
    """The sheet's signal across itself, expected: a band ``thickness`` wide, smeared by
    ``spread`` and blurred by ``blur`` (a box of the smeared width with the blur and the
    smear's spread as one Gaussian edge), peak 1."""
    h = 0.5 * max(thickness, spread)
    sig = float(np.hypot(blur, min(thickness, spread) / np.sqrt(12.0)))
    T = ndtr((v + h) / sig) - ndtr((v - h) / sig)
    return T / (ndtr(h / sig) - ndtr(-h / sig))


def refine_end(sig: np.ndarray, xy, d, *, thickness: float, blur: float, back: float,
               spread: float = 0.0, lateral: bool = True, passes: int = 3,
               across: tuple[float, float] | None = None) -> EndFit:
    """Refine a rough end ``xy`` with outward tangent ``d`` on the signal image ``sig``.

    Parameters
    ----------
    sig : ndarray (H, W) float32
        Polarity-corrected, background-removed signal (the sheet positive).
    xy, d : (2,) arrays
        Rough end (within a few px) and unit tangent pointing out of the sheet.
    thickness, blur : float
        The sheet's thickness and the edge blur sigma (px), from the lower layer.
    back : float
        Length of sheet behind the end that the fit may use (px).
    spread : float
        Expected smear across the sheet during the exposure (px): widens the strip.
    lateral : bool
        False keeps the lateral position as given (a tip lying on the table).
    across : (float, float), optional
        The strip's extent across the sheet (px, along n = d turned +90 deg); default
        symmetric, wide enough for the thickness, the blur and the smear.
    """
    xy = np.asarray(xy, float).copy()
    d = np.asarray(d, float) / np.hypot(*d)
    half = 0.5 * thickness + 3.0 * blur + 0.5 * spread + 2.0
    ahead = max(4.0 * blur + 6.0, 8.0)
    u = np.arange(-back, ahead + 1e-9, STEP)
    lo, hi = (-half, half) if across is None else across
    v = np.arange(lo, hi + 1e-9, STEP)
    core = np.abs(v) <= core_half(thickness, blur, spread) if across is None else \
        np.ones(v.size, bool)
    # the along profile: the strip's rows weighted across by the band's expected signal
    # (a matched filter: the edges of the core, mostly noise, weigh little), scaled so that
    # a band of that shape gives the plain sum's level. The blurred square end is
    # separable (the end's step times the band's profile), so any weights across keep the
    # step where it is; these lower its noise (along RMS on the 8-bit 3% noise clip 0.049
    # -> 0.033 px)
    bend = {}      # the centreline's curved terms from the last pass: the weights follow it
    straight = np.where(core, band_template(v, thickness, blur, spread), 0.0)
    straight *= straight.sum() / np.sum(straight * straight)
    fit = None
    for _ in range(passes):
        S = sample_strip(sig, xy, d, u, v)
        rows_ok = ~np.isnan(S).any(axis=1)
        if rows_ok.sum() < 0.6 * u.size or not rows_ok[u > 0].any():
            return EndFit(xy, d, np.nan, np.nan, np.nan, np.nan, np.nan, False, "out_of_frame")
        if across is None:
            # (behind a curved end the band leaves the strip's rows: weights on the rows
            # would tilt the plateau and pull the step, 0.013 px on a 370 px radius)
            uc = np.minimum(u[rows_ok], 0.0)
            if bend:
                shift = sum(c * uc ** k for k, c in bend.items())
                # (no farther than the band's half: a bend beyond it is not the sheet's)
                shift = np.clip(shift, -0.5 * thickness, 0.5 * thickness)
                Wv = band_template(v[None, :] - shift[:, None], thickness, blur, spread) * core
                Wv *= (Wv.sum(axis=1) / np.maximum(np.sum(Wv * Wv, axis=1), 1e-12))[:, None]
                P = np.einsum("ij,ij->i", S[rows_ok], Wv) * STEP
            else:
                P = (S[rows_ok] @ straight) * STEP
        else:
            P = S[rows_ok].sum(axis=1) * STEP
        uu = u[rows_ok]
        p, cov, _ = robust_step(uu, P, 0.0, blur + 0.5)
        c, A, u0, s = p
        if not (A > 0 and np.isfinite(cov[2, 2])):
            return EndFit(xy, d, np.nan, np.nan, A, s, c, False, "no_step")
        if not (uu[0] + 2.0 < u0 < uu[-1] - 1.0):
            why = "out_of_frame" if not rows_ok.all() else "step_outside_window"
            return EndFit(xy, d, np.nan, np.nan, A, s, c, False, why)
        along_err = float(np.sqrt(cov[2, 2] / STEP))
        off, slope, lat_err, end_off = 0.0, 0.0, 0.0, 0.0
        if lateral:
            body = rows_ok & (u < u0 - 2.0 * s - 1.0) & (u > u0 - back)
            if body.sum() < 6:
                return EndFit(xy, d, np.nan, np.nan, A, s, c, False, "too_short")
            Sb = S[body]
            thr = 0.15 * float(np.mean(Sb.max(axis=1)))
            Wt = np.clip(Sb - thr, 0.0, None)
            mass = Wt.sum(axis=1)
            good = mass > 0.25 * float(np.mean(mass))
            good &= _typical_rows(mass, good)
            cen = (Wt @ v) / np.maximum(mass, 1e-12)
            x = u[body][good] - u0
            # the free end carries neither moment nor shear, so near it the curvature grows
            # as the square of the distance (a distributed load, weight or inertia): the
            # centreline is a + b x + c x^4 (x from the end). A linear fit would leave the
            # curvature's offset; a quadratic, used before, extrapolates more noise to the
            # end (lateral RMS on the 8-bit 3% noise clip 0.056 -> 0.038 px, shipped l22
            # 0.013 -> 0.009). An end that is curved after all (a sheet with a natural
            # curvature, or not a free end) is fitted better by a quadratic, by more than
            # the noise allows: then the quadratic is kept. Too short a stretch: linear
            powers = (0, 1) if not (x.size > 8 and -x.min() > 10.0) else \
                (0, 1, 2) if _curved_end(x, cen[good], mass[good]) else (0, 1, 4)
            off, slope, lat_err, bend = _poly_at_zero(x, cen[good], mass[good], powers)
            if 2 not in powers:
                bend = {}    # a free end is straight at the end: its weights need not bend
            lat_err /= np.sqrt(STEP)
            end_off = _end_rows_offset(S, u, v, rows_ok & (u >= u0 - 2.0 * s - 1.0) & (u <= u0),
                                       u0, off, slope, thr, float(np.median(mass[good])))
        n = np.array([-d[1], d[0]])
        xy = xy + u0 * d + off * n
        d = d + slope * n
        d /= np.hypot(*d)
        if end_off > END_OFFSET_PX:
            # something else at the end itself: the end is known to within what it shows
            along_err = float(np.hypot(along_err, end_off))
            lat_err = float(np.hypot(lat_err, end_off))
        fit = EndFit(xy.copy(), d.copy(), along_err, lat_err, float(A), float(s), float(c), True,
                     end_offset=end_off)
        if abs(u0) < 0.25 and abs(off) < 0.25 and abs(slope) < 0.01:
            break          # the strip was centred on the end already: another pass changes little
    return fit


def end_errors(fit: EndFit) -> tuple[float, float]:
    """One-sigma errors in x and y from the along/lateral errors of a fit."""
    d = fit.direction
    ex = np.hypot(fit.along_err * d[0], fit.lateral_err * d[1])
    ey = np.hypot(fit.along_err * d[1], fit.lateral_err * d[0])
    return float(ex), float(ey)
