"""The energetic and mechanical response against L/L0, and its transitions.

From report.csv (one row per report; reduced units):

- ``Eb_Es = E_bend / E_stretch`` (NaN where E_stretch is 0);
- ``E_tot/E_0``: E_total (potential + kinetic) over its value E_0 at
  L/L0 = 0.99 (interpolated; the nearest row if the run does not reach it);
- ``F/F_0``: the moving wall's force F_wall over F_0, its smoothed value at
  L/L0 = 0.99 (same rule);
- ``Y = -(L0 / A) dF/dL`` with ``A = 2 pi R0 t`` (epsilon/sigma^3), the slope
  from :func:`smooth_derivative`.

**Derivative.**  ``smooth_derivative(x, y, width)`` fits a straight line by
least squares to the points within ``|x - x_i| <= width/2`` of each x_i and
returns its slope: unbiased for a linear y, and its noise falls as
``width^(-3/2)``; it needs no even spacing.

**Transitions.**  At each point i, three models are fitted by least squares
to the ``w`` points on each side (default: the points within 0.01 in L/L0) (x relative
to x_i): a quadratic (smooth, 3 parameters), a hinge (continuous, its slope changing at x_i, 3 parameters)
and a step (two independent lines, 4 parameters).  With sigma the noise of
the curve (from the median absolute second difference, exact for white
noise, insensitive to a few jumps):

- a **jump** at i: ``(min(RSS_quad, RSS_hinge) - RSS_step) / sigma^2 >=
  jump_score`` (25: a 5-sigma improvement from one extra parameter) and the
  step's size ``|right(x_i) - left(x_i)| >= jump_rel`` times the curve's
  range (2%); a jump is a discontinuity no smooth or kinked curve fits;
- a **kink** at i: ``(RSS_quad - RSS_hinge) / sigma^2 >= kink_score`` (25),
  not within w points of a jump, and the slope change ``>= kink_rel`` (0.3)
  times the curve's mean slope magnitude ``range / span``: a smooth curve is
  fitted by the quadratic as well as by any hinge, so it gives no kinks
  however noisy it is;
- each transition is the local maximum of its score; two are at least w
  points apart.

The defaults apply jumps to E_tot and F and kinks to E_b/E_s, as the study
reads them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

__all__ = [
    "smooth_derivative",
    "noise_sigma",
    "find_transitions",
    "Transition",
    "response_curves",
    "youngs_modulus",
    "reference_value",
]


def smooth_derivative(x: np.ndarray, y: np.ndarray, width: float) -> np.ndarray:
    """dy/dx by a local least-squares line over ``|x - x_i| <= width/2``.

    Non-finite y values are left out of the fits.

    Parameters
    ----------
    x : ndarray, shape (n,)
        Abscissae, monotonic (either direction); need not be evenly spaced.
    y : ndarray, shape (n,)
        Ordinates.
    width : float
        Full width of the window, in the units of ``x``.

    Returns
    -------
    ndarray, shape (n,)
        The slope at each x_i, in units of y per unit of x (NaN where fewer than 3 points fall in the
        window).
    """
    x, y = np.asarray(x, float), np.asarray(y, float)
    order = np.argsort(x)
    xs, ys = x[order], y[order]
    good = np.isfinite(ys)
    cx = np.concatenate([[0], np.cumsum(np.where(good, xs, 0))])
    cy = np.concatenate([[0], np.cumsum(np.where(good, ys, 0))])
    cxx = np.concatenate([[0], np.cumsum(np.where(good, xs * xs, 0))])
    cxy = np.concatenate([[0], np.cumsum(np.where(good, xs * ys, 0))])
    cn = np.concatenate([[0], np.cumsum(good)])
    lo = np.searchsorted(xs, xs - width / 2, side="left")
    hi = np.searchsorted(xs, xs + width / 2, side="right")
    n = cn[hi] - cn[lo]
    sx, sy, sxx, sxy = cx[hi] - cx[lo], cy[hi] - cy[lo], cxx[hi] - cxx[lo], cxy[hi] - cxy[lo]
    with np.errstate(invalid="ignore", divide="ignore"):
        den = n * sxx - sx * sx
        slope = np.where((n >= 3) & (den > 0), (n * sxy - sx * sy) / den, np.nan)
    out = np.empty_like(slope)
    out[order] = slope
    return out


def noise_sigma(y: np.ndarray, w: int = 0) -> float:
    """Noise sigma of a curve, robust to a few jumps.

    With ``w = 0``: median |second difference| / (0.6745 sqrt(6)), exact for white noise.
    With ``w > 0``: 1.4826 times the median absolute residual from a running
    least-squares line over w points, so fluctuations correlated over fewer
    than w points (thermal waves in a fast run) count as noise too; the larger
    of the two is returned.

    Parameters
    ----------
    y : ndarray, shape (n,)
        The curve, in report order (evenly spaced points assumed); non-finite differences and residuals
        are left out.
    w : int, default 0
        Points of the running line; ``w <= 2`` or ``n < 2 w`` gives the white-noise estimate alone.

    Returns
    -------
    float
        The noise sigma, in the units of ``y`` (0.0 for fewer than 3 finite points).
    """
    y = np.asarray(y, float)
    d2 = np.diff(y, 2)
    d2 = d2[np.isfinite(d2)]
    white = float(np.median(np.abs(d2)) / (0.6745 * np.sqrt(6))) if len(d2) else 0.0
    if w <= 2 or len(y) < 2 * w:
        return white
    t = np.arange(len(y), dtype=float)
    kernel = np.ones(w)
    n = np.convolve(np.ones_like(y), kernel, "same")
    sy, st = np.convolve(y, kernel, "same"), np.convolve(t, kernel, "same")
    sty, stt = np.convolve(t * y, kernel, "same"), np.convolve(t * t, kernel, "same")
    slope = (n * sty - st * sy) / (n * stt - st * st)
    fit = (sy - slope * st) / n + slope * t
    r = (y - fit)[w:-w]
    r = r[np.isfinite(r)]
    # a residual from a w-point line has variance sigma^2 (1 - 2/w) roughly; undo it
    corr = 1.4826 * float(np.median(np.abs(r))) / np.sqrt(max(1 - 2.0 / w, 0.1)) if len(r) else 0.0
    return max(white, corr)


@dataclass
class Transition:
    """One transition of a curve y(x), found by :func:`find_transitions`.

    Parameters
    ----------
    index : int
        Index i of the point in the arrays given (report order).
    x : float
        x at the transition (L/L0).
    kind : str
        "jump" or "kink".
    quantity : str
        The quantity's name.
    before, after : float
        The fitted values (jump, units of y) or slopes (kink, units of y per unit of x) just before and
        after.
    score : float
        The RSS improvement over sigma^2 (see the module docstring).
    """

    index: int
    x: float
    kind: str
    quantity: str
    before: float
    after: float
    score: float


def _batch_rss(X, y):
    """Least squares for a stack of problems: X shape=(b, n, p), y shape=(b, n) -> (rss (b,), coef (b, p))."""
    Xt = np.swapaxes(X, 1, 2)
    A, b = Xt @ X, Xt @ y[..., None]
    try:
        coef = np.linalg.solve(A, b)
    except np.linalg.LinAlgError:  # a window whose x repeat (an adaptive run holding its wall)
        coef = np.linalg.pinv(A) @ b  # the minimum-norm least-squares fit

    r = y - (X @ coef)[..., 0]
    return (r * r).sum(axis=1), coef[..., 0]


def find_transitions(
    x: np.ndarray,
    y: np.ndarray,
    quantity: str = "y",
    kinds=("jump", "kink"),
    w: int | None = None,
    window: float = 0.01,
    jump_score: float = 25.0,
    kink_score: float = 25.0,
    jump_rel: float = 0.02,
    kink_rel: float = 0.3,
) -> list[Transition]:
    """Jumps and kinks of y(x) (see the module docstring).

    Points where x or y is not finite are left out.

    Parameters
    ----------
    x : ndarray, shape (n,)
        Abscissae (L/L0) in report order; need not be evenly spaced.
    y : ndarray, shape (n,)
        The curve.
    quantity : str, default "y"
        The name stored in each Transition.
    kinds : sequence of str, default ("jump", "kink")
        Which transitions to look for.
    w : int, optional
        Points on each side; default: those within ``window`` of x (from the median spacing), at least
        8, at most n // 20 (8 wins when n // 20 < 8).
    window : float, default 0.01
        The default ``w``'s half-width, in the units of ``x``.
    jump_score : float, default 25.0
        Least RSS improvement of the step over sigma^2 for a jump.
    kink_score : float, default 25.0
        Least RSS improvement of the hinge over the quadratic, over sigma^2, for a kink.
    jump_rel : float, default 0.02
        Least step size, as a fraction of the range of y.
    kink_rel : float, default 0.3
        Least slope change, as a fraction of the curve's mean slope magnitude (range of y / span of x).

    Returns
    -------
    list of Transition
        The transitions ordered along the curve; empty when fewer than 2 w + 1 points are finite.
    """
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    idx = np.flatnonzero(ok)
    x, y = x[ok], y[ok]
    n = len(x)
    if not w:
        dx = float(np.median(np.abs(np.diff(x)))) if n > 1 else 0.0
        w = max(8, min(n // 20, int(round(window / dx)) if dx > 0 else 8))
    if n < 2 * w + 1:
        return []
    sigma = noise_sigma(y, w)
    rng = float(np.ptp(y))
    span = float(np.ptp(x))
    sigma = max(sigma, 1e-9 * max(rng, 1e-300))
    jump_s = np.zeros(n)
    kink_s = np.zeros(n)
    fit_step = np.zeros((n, 4))
    fit_hinge = np.zeros((n, 3))
    left = np.arange(2 * w) < w
    centres = np.arange(w, n - w)
    chunk = max(1, 4_000_000 // (2 * w * 4))  # batched least squares, in chunks of bounded memory
    for start in range(0, len(centres), chunk):
        c = centres[start : start + chunk]
        rows = c[:, None] + np.arange(-w, w)[None, :]
        t = x[rows] - x[c][:, None]
        scale = np.abs(t).max(axis=1, keepdims=True)
        scale[scale == 0] = 1.0
        t = t / scale  # O(1) for a well-conditioned fit; slopes are scaled back below
        ys = y[rows]
        ones = np.ones_like(t)
        tl, tr = np.where(left, t, 0.0), np.where(left, 0.0, t)
        L_ = np.broadcast_to(left, t.shape).astype(float)
        rq, _ = _batch_rss(np.stack([ones, t, t * t], axis=-1), ys)
        rh, ch = _batch_rss(np.stack([ones, tl, tr], axis=-1), ys)
        rs, cs = _batch_rss(np.stack([L_, tl, 1.0 - L_, tr], axis=-1), ys)
        jump_s[c] = (np.minimum(rq, rh) - rs) / sigma**2
        kink_s[c] = (rq - rh) / sigma**2
        cs[:, [1, 3]] /= scale
        ch[:, 1:] /= scale
        fit_step[c], fit_hinge[c] = cs, ch
    fits = {int(i): (fit_step[i, 0], fit_step[i, 2], fit_hinge[i, 1], fit_hinge[i, 2]) for i in centres}
    out = []

    def local_maxima(score, thr):
        cand = [
            i
            for i in range(w, n - w)
            if score[i] >= thr and score[i] == score[max(0, i - w) : i + w + 1].max()
        ]
        return cand

    jumps = []
    if "jump" in kinds:
        for i in local_maxima(jump_s, jump_score):
            before, after = fits[i][0], fits[i][1]
            if abs(after - before) >= jump_rel * rng:
                jumps.append(i)
                out.append(
                    Transition(
                        int(idx[i]),
                        float(x[i]),
                        "jump",
                        quantity,
                        float(before),
                        float(after),
                        float(jump_s[i]),
                    )
                )
    if "kink" in kinds:
        mean_slope = rng / span if span > 0 else 0.0
        for i in local_maxima(kink_s, kink_score):
            if any(abs(i - j) <= w for j in jumps):
                continue
            s_before, s_after = fits[i][2], fits[i][3]
            if abs(s_after - s_before) >= kink_rel * mean_slope:
                out.append(
                    Transition(
                        int(idx[i]),
                        float(x[i]),
                        "kink",
                        quantity,
                        float(s_before),
                        float(s_after),
                        float(kink_s[i]),
                    )
                )
    out.sort(key=lambda t: t.index)
    return out


def reference_value(x: np.ndarray, y: np.ndarray, at: float = 0.99) -> float:
    """y at x = at, linearly interpolated; the value at the nearest x if ``at`` lies outside.

    Parameters
    ----------
    x : ndarray, shape (n,)
        Abscissae, any order; points where x or y is not finite are left out.
    y : ndarray, shape (n,)
        Ordinates.
    at : float, default 0.99
        Where to read y.

    Returns
    -------
    float
        y at ``at``, in the units of ``y``; NaN when no point is finite.
    """
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if not len(x):
        return float("nan")
    order = np.argsort(x)
    xs, ys = x[order], y[order]
    if xs[0] <= at <= xs[-1]:
        return float(np.interp(at, xs, ys))
    return float(ys[np.argmin(np.abs(xs - at))])


def youngs_modulus(L: np.ndarray, F: np.ndarray, L0: float, R0: float, t: float, width: float) -> np.ndarray:
    """Y = -(L0 / A) dF/dL, A = 2 pi R0 t, the slope from :func:`smooth_derivative`.

    Parameters
    ----------
    L : ndarray, shape (n,)
        Shell length, in sigma.
    F : ndarray, shape (n,)
        Wall force, in epsilon/sigma.
    L0 : float
        Reference length, in sigma.
    R0 : float
        Shell radius, in sigma.
    t : float
        Shell thickness, in sigma.
    width : float
        The derivative's window, in sigma.

    Returns
    -------
    ndarray, shape (n,)
        Y in epsilon/sigma^3.
    """
    return -(L0 / (2 * np.pi * R0 * t)) * smooth_derivative(L, F, width)


def response_curves(
    report: pd.DataFrame, L0: float, R0: float, t: float, width: float = 0.01, at: float = 0.99
) -> pd.DataFrame:
    """The study's four curves from report.csv's columns.

    F_0 is the mean of F_wall over the rows within ``width/2`` of ``at`` when there are at least 3,
    else :func:`reference_value`; E_0 is :func:`reference_value` of E_total.

    Parameters
    ----------
    report : DataFrame
        report.csv's rows: columns step, L_over_L0, E_stretch, E_bend, E_total (epsilon) and F_wall
        (epsilon/sigma).
    L0 : float
        Reference length, in sigma.
    R0 : float
        Shell radius, in sigma.
    t : float
        Shell thickness, in sigma.
    width : float, default 0.01
        The derivative window, in L/L0.
    at : float, default 0.99
        The L/L0 of the reference values E_0 and F_0.

    Returns
    -------
    DataFrame
        Columns step, L_over_L0, Eb_Es, E_tot_over_E0, F_over_F0, Y (epsilon/sigma^3), and E_0, F_0 and
        A = 2 pi R0 t in ``.attrs``.
    """
    x = report["L_over_L0"].to_numpy(float)
    es = report["E_stretch"].to_numpy(float)
    with np.errstate(invalid="ignore", divide="ignore"):
        eb_es = np.where(es > 0, report["E_bend"].to_numpy(float) / es, np.nan)
    e_tot = report["E_total"].to_numpy(float)
    F = report["F_wall"].to_numpy(float)
    E0 = reference_value(x, e_tot, at)
    # F_0 from the locally fitted line, less noisy than one row
    near = np.abs(x - at) <= width / 2
    F0 = float(np.mean(F[near])) if near.sum() >= 3 else reference_value(x, F, at)
    Y = youngs_modulus(x * L0, F, L0, R0, t, width * L0)
    out = pd.DataFrame(
        {
            "step": report["step"].to_numpy(),
            "L_over_L0": x,
            "Eb_Es": eb_es,
            "E_tot_over_E0": e_tot / E0 if E0 else np.nan,
            "F_over_F0": F / F0 if F0 else np.nan,
            "Y": Y,
        }
    )
    out.attrs.update(E_0=E0, F_0=F0, A=2 * np.pi * R0 * t)
    return out
